#include "libcal/io/text_fields.h"

#include <gtest/gtest.h>

namespace calbench {
namespace {

TEST(TextFields, TrimsBlanksAndSpreadsheetQuotes) {
  EXPECT_EQ(TrimField("  \"12.5\"\r"), "12.5");
  EXPECT_EQ(TrimField("\t'mm' "), "mm");
  EXPECT_EQ(TrimField("a b"), "a b");  // inner blanks stay
  EXPECT_EQ(TrimField(" \" \" "), "");
  EXPECT_EQ(TrimField("--x--", "-"), "x");
}

TEST(TextFields, LowersAsciiOnly) {
  EXPECT_EQ(AsciiLower("Target_Position MM"), "target_position mm");
  EXPECT_EQ(AsciiLower("\xC2\xB5m"), "\xC2\xB5m");  // "µm" unchanged
}

}  // namespace
}  // namespace calbench
