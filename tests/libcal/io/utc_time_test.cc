#include "libcal/io/utc_time.h"

#include <gtest/gtest.h>

namespace calbench {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using std::chrono::system_clock;

TEST(UtcTime, Epoch) {
  EXPECT_EQ(FormatUtcIso8601(system_clock::time_point{}), "1970-01-01T00:00:00Z");
  EXPECT_EQ(FormatUtcCompact(system_clock::time_point{}), "19700101T000000Z");
}

TEST(UtcTime, KnownInstant) {
  const system_clock::time_point t{seconds(1797130030)};
  EXPECT_EQ(FormatUtcIso8601(t), "2026-12-13T02:47:10Z");
  EXPECT_EQ(FormatUtcCompact(t), "20261213T024710Z");
}

TEST(UtcTime, TruncatesSubSecondsTowardThePast) {
  const system_clock::time_point t{seconds(1797130030)};
  EXPECT_EQ(FormatUtcIso8601(t + milliseconds(999)), "2026-12-13T02:47:10Z");
  EXPECT_EQ(FormatUtcIso8601(system_clock::time_point{} - milliseconds(1)), "1969-12-31T23:59:59Z");
}

TEST(UtcTime, LeapDay) {
  // 2024-02-29T12:00:00Z
  EXPECT_EQ(FormatUtcIso8601(system_clock::time_point{seconds(1709208000)}), "2024-02-29T12:00:00Z");
}

}  // namespace
}  // namespace calbench
