#include "libcal/io/document_error.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/libcal/io/test_util.h"

namespace calbench {
namespace {

using ::calbench::testing::TempDir;
using ::calbench::testing::WriteFile;
using ::testing::HasSubstr;
using Json = nlohmann::json;

// Calls f and returns the DocumentError it must throw.
template <typename F>
DocumentError Catch(F&& f) {
  try {
    f();
  } catch (const DocumentError& e) {
    return e;
  }
  ADD_FAILURE() << "no DocumentError thrown";
  return DocumentError("", "", "");
}

TEST(DocumentError, MessageNamesFilePointerAndDetail) {
  const DocumentError e("cal.json", "/transforms/0/matrix/1/2", "expected a number");
  EXPECT_STREQ(e.what(), "cal.json: /transforms/0/matrix/1/2: expected a number");
  EXPECT_EQ(e.file(), "cal.json");
  EXPECT_EQ(e.pointer(), "/transforms/0/matrix/1/2");
  EXPECT_EQ(e.detail(), "expected a number");
  EXPECT_STREQ(DocumentError("f", "", "x").what(), "f: <root>: x");
}

TEST(DocumentError, EscapesPointerTokens) {
  EXPECT_EQ(EscapePointerToken("a/b~c"), "a~1b~0c");
  const Json j = {{"a/b", {{"~", "x"}}}};
  const JsonNode root(j, "f.json");
  const DocumentError e = Catch([&] { root.At("a/b").At("~").Integer(); });
  EXPECT_EQ(e.pointer(), "/a~1b/~0");
  EXPECT_TRUE(j.contains(Json::json_pointer(e.pointer())));  // a valid RFC 6901 pointer
}

TEST(DocumentError, NodeReportsPathAndExpectation) {
  const Json j = Json::parse(R"({"board": {"size": [10, "7"], "square": -3, "ok": 1.5}})");
  const JsonNode root(j, "board.json");
  const DocumentError e = Catch([&] { root.At("board").At("size").At(1).PositiveInt(); });
  EXPECT_EQ(e.file(), "board.json");
  EXPECT_EQ(e.pointer(), "/board/size/1");
  EXPECT_EQ(e.detail(), "expected an integer, got string \"7\"");
  EXPECT_EQ(Catch([&] { root.At("board").At("square").PositiveNumber(); }).detail(),
            "expected a number > 0, got integer -3");
  EXPECT_EQ(Catch([&] { root.At("board").At("missing"); }).detail(),
            "missing required member \"missing\"");
  EXPECT_EQ(Catch([&] { root.At("board").At("size").At(5); }).pointer(), "/board/size");
  EXPECT_EQ(Catch([&] { root.At("board").At("size").ArraySize(3); }).detail(),
            "expected an array of 3 elements, got 2");
  EXPECT_EQ(Catch([&] { root.At("board").At("ok").Integer(); }).pointer(), "/board/ok");
  EXPECT_EQ(Catch([&] { root.At("board").At("ok").At("x"); }).detail(),
            "expected an object, got number 1.5");
}

TEST(DocumentError, TypedReadsAcceptValidValues) {
  const Json j = Json::parse(R"({"i": 3, "d": 2.5, "z": 0, "s": "x", "b": false, "o": {}})");
  const JsonNode root(j, "f");
  EXPECT_EQ(root.At("i").PositiveInt(), 3);
  EXPECT_EQ(root.At("i").Number(), 3.0);
  EXPECT_EQ(root.At("d").PositiveNumber(), 2.5);
  EXPECT_EQ(root.At("z").NonNegativeNumber(), 0.0);
  EXPECT_EQ(root.At("s").NonEmptyString(), "x");
  EXPECT_FALSE(root.At("b").Bool());
  EXPECT_FALSE(root.Find("absent"));
  EXPECT_EQ(root.Find("o")->pointer(), "/o");
  EXPECT_THROW(root.At("z").PositiveInt(), DocumentError);
  EXPECT_THROW(root.At("s").Bool(), DocumentError);
}

TEST(DocumentError, IntegerRejectsFloatsEvenIfWhole) {
  const Json j = Json::parse(R"({"a": 1.0, "b": 18446744073709551615})");
  const JsonNode root(j, "f");
  EXPECT_THROW(root.At("a").Integer(), DocumentError);
  EXPECT_THROW(root.At("b").Integer(), DocumentError);  // beyond long long
}

TEST(DocumentError, DescribeValueElidesLongValues) {
  EXPECT_EQ(DescribeValue("cm"), "string \"cm\"");
  EXPECT_EQ(DescribeValue(Json::array()), "array []");
  const std::string long_text = DescribeValue(Json(std::vector<int>(100, 1)));
  EXPECT_LT(long_text.size(), 80u);
  EXPECT_THAT(long_text, HasSubstr("..."));
}

TEST(DocumentError, ReadJsonFileNamesFileOnEveryFailure) {
  TempDir dir;
  EXPECT_THAT(Catch([&] { ReadJsonFile((dir / "none.json").string()); }).what(),
              HasSubstr((dir / "none.json").string() + ": <root>: cannot open"));
  WriteFile(dir / "cut.json", R"({"a": [1, 2)");
  const DocumentError cut = Catch([&] { ReadJsonFile((dir / "cut.json").string()); });
  EXPECT_EQ(cut.file(), (dir / "cut.json").string());
  EXPECT_THAT(cut.detail(), HasSubstr("ends prematurely after 11 bytes"));
  WriteFile(dir / "junk.json", R"({"a": 1} trailing)");
  EXPECT_THAT(Catch([&] { ReadJsonFile((dir / "junk.json").string()); }).detail(),
              HasSubstr("error at byte 12 of 17"));
  EXPECT_THAT(Catch([&] { ReadJsonFile(dir.path().string()); }).detail(), HasSubstr("directory"));
  WriteFile(dir / "good.json", R"({"a": 1})");
  EXPECT_EQ(ReadJsonFile((dir / "good.json").string())["a"], 1);
}

}  // namespace
}  // namespace calbench
