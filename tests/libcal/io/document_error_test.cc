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
  EXPECT_THAT(cut.detail(), HasSubstr("restore it"));  // what to do
  WriteFile(dir / "junk.json", R"({"a": 1} trailing)");
  EXPECT_THAT(Catch([&] { ReadJsonFile((dir / "junk.json").string()); }).detail(),
              HasSubstr("line 1, column 12 (error at byte 12 of 17)"));
  EXPECT_THAT(Catch([&] { ReadJsonFile(dir.path().string()); }).detail(), HasSubstr("directory"));
  WriteFile(dir / "good.json", R"({"a": 1})");
  EXPECT_EQ(ReadJsonFile((dir / "good.json").string())["a"], 1);
}

// ---- Hostile files (issue 9, section 5) -------------------------------------

Json DeepArray(int depth) {
  Json v = 1;
  for (int i = 0; i < depth; ++i) {  // moved, not copied: no recursion
    Json wrapper = Json::array();
    wrapper.push_back(std::move(v));
    v = std::move(wrapper);
  }
  return v;
}

// DescribeValue dumped the whole value recursively, so the error message for
// a ~100,000-deep value overflowed the stack.
TEST(DocumentError, DescribeValueIsShortAndSafeOnAnyDepth) {
  const Json deep = DeepArray(100000);
  const std::string text = DescribeValue(deep);
  EXPECT_EQ(text, "array [[[[...]]]]");
  EXPECT_EQ(DescribeValue(Json::parse(R"({"a": [1, 2]})")), "object {\"a\":[1,2]}");
  const JsonNode node(deep, "deep.json");
  EXPECT_EQ(Catch([&] { node.Number(); }).detail(), "expected a number, got array [[[[...]]]]");
}

TEST(DocumentError, ParserRefusesDeepNestingNamingTheSourceAndPointer) {
  const std::string text = "{\"a\": [" + std::string(100000, '[') + std::string(100000, ']') + "]}";
  const DocumentError e = Catch([&] { ParseJsonText(text, "deep.json"); });
  EXPECT_EQ(e.file(), "deep.json");
  std::string pointer = "/a";
  for (int i = 0; i < 63; ++i) pointer += "/0";
  EXPECT_EQ(e.pointer(), pointer);
  EXPECT_THAT(e.detail(), HasSubstr("nested deeper than 64 arrays/objects"));
  // 64 levels are fine.
  const std::string ok = std::string(64, '[') + std::string(64, ']');
  EXPECT_NO_THROW(ParseJsonText(ok, "ok.json"));
  EXPECT_THROW(ParseJsonText("[" + ok + "]", "65.json"), DocumentError);
}

TEST(DocumentError, ParserRefusesLongStringsAndDuplicateMembers) {
  const DocumentError value = Catch([&] {
    ParseJsonText("{\"frames\": [\"a\", \"" + std::string(50000, 'x') + "\"]}", "long.json");
  });
  EXPECT_EQ(value.pointer(), "/frames/1");
  EXPECT_EQ(value.detail().find("a string of 50000 bytes, longer than the 4096 allowed"), 0u);
  const DocumentError key = Catch([&] { ParseJsonText("{\"" + std::string(5000, 'k') + "\": 1}", "key.json"); });
  EXPECT_THAT(key.detail(), HasSubstr("a member name of 5000 bytes"));
  EXPECT_EQ(key.pointer(), "");
  // The pointer is that of the value being read, also after a nested object.
  EXPECT_EQ(Catch([&] { ParseJsonText(R"({"a": {"b": [1]}, "c": 1e999})", "f.json"); }).pointer(), "/c");
  EXPECT_EQ(Catch([&] { ParseJsonText(R"({"a": {"b": 1} "c": 2})", "f.json"); }).pointer(), "/a");
  const DocumentError twice = Catch([&] { ParseJsonText(R"({"a": {"b": 1, "b": 2}})", "dup.json"); });
  EXPECT_EQ(twice.pointer(), "/a/b");
  EXPECT_THAT(twice.detail(), HasSubstr("duplicate member \"b\""));
  EXPECT_EQ(ParseJsonText(std::string("\"") + std::string(4096, 'x') + "\"", "max.json").size(), 1u);
}

// 1e309 gave "[json.exception.out_of_range.406] number overflow parsing
// '1e309'" without the file.
TEST(DocumentError, NumberBeyondADoubleNamesSourceLinePointerAndWhatToDo) {
  const DocumentError e = Catch([&] { ParseJsonText("{\n  \"glass\": [1,\n 1e309]}", "mirror.json"); });
  EXPECT_EQ(e.file(), "mirror.json");
  EXPECT_EQ(e.pointer(), "/glass/1");
  EXPECT_EQ(e.detail(), "line 3, column 2: the number 1e309 is beyond the range of a double (+-1.8e308): fix the value");
  EXPECT_THAT(Catch([&] { ParseJsonText("-1e400", "x.json"); }).detail(), HasSubstr("-1e400"));
}

TEST(DocumentError, SyntaxErrorsGiveLineAndColumnWithoutNlohmannsPrefix) {
  const DocumentError e = Catch([&] { ParseJsonText("{\n  \"a\": 1,\n  \"b\": tru\n}", "f.json"); });
  EXPECT_EQ(e.pointer(), "/b");
  EXPECT_THAT(e.detail(), HasSubstr("not valid JSON at line 3, column"));
  EXPECT_THAT(e.detail(), HasSubstr("invalid literal"));
  EXPECT_THAT(e.detail(), ::testing::Not(HasSubstr("json.exception")));
  // Bytes that are not UTF-8 in a string.
  EXPECT_THAT(Catch([&] { ParseJsonText("[\"\xff\"]", "f.json"); }).detail(), HasSubstr("UTF-8"));
}

TEST(DocumentError, ReadJsonFileRefusesEndlessOrHugeFiles) {
  const DocumentError e = Catch([&] { ReadJsonFile("/dev/zero"); });
  EXPECT_EQ(e.file(), "/dev/zero");
  EXPECT_THAT(e.detail(), HasSubstr("larger than the 128 MiB"));
}

TEST(DocumentError, CheckJsonLimitsWalksInMemoryValuesWithoutRecursion) {
  const DocumentError deep = Catch([&] { CheckJsonLimits(DeepArray(100000), "mem", "/results"); });
  EXPECT_EQ(deep.file(), "mem");
  EXPECT_EQ(std::count(deep.pointer().begin(), deep.pointer().end(), '/'), 64);
  EXPECT_THAT(deep.pointer(), ::testing::StartsWith("/results/0/0"));
  EXPECT_NO_THROW(CheckJsonLimits(DeepArray(64), "mem"));  // as the parser: 64 containers
  EXPECT_THROW(CheckJsonLimits(DeepArray(65), "mem"), DocumentError);
  EXPECT_THROW(CheckJsonLimits(DeepArray(63), "mem", "/results/x"), DocumentError);
  const Json long_string = {{"x", {1, std::string(5000, 'a')}}};
  EXPECT_EQ(Catch([&] { CheckJsonLimits(long_string, "mem"); }).pointer(), "/x/1");
  const Json long_key = {{std::string(5000, 'k'), 1}};
  EXPECT_THAT(Catch([&] { CheckJsonLimits(long_key, "mem"); }).detail(), HasSubstr("a member name of 5000 bytes"));
  EXPECT_EQ(Catch([&] { CheckJsonLimits(long_key, "mem"); }).pointer(), "");
}

TEST(DocumentError, ForEachJsonValueGivesPathsParentsFirst) {
  const Json j = Json::parse(R"({"a": [10, {"b/c": null}], "d": 2})");
  std::vector<std::string> seen;
  ForEachJsonValue(j, [&](const std::vector<std::string>& path, const Json& v) {
    seen.push_back(ToJsonPointer(path) + "=" + v.type_name());
    return !(v.is_object() && path.size() == 2);  // do not enter /a/1
  });
  EXPECT_EQ(seen, (std::vector<std::string>{"=object", "/a=array", "/a/0=number", "/a/1=object", "/d=number"}));
}

TEST(DocumentError, NumberInAndIntInStateTheRange) {
  const Json j = Json::parse(R"({"t": 9.2e18, "s": "2", "n": 300, "f": 1.5})");
  const JsonNode root(j, "m.json");
  EXPECT_EQ(Catch([&] { root.At("t").NumberIn(0.1, 20, "a thickness in mm"); }).detail(),
            "expected a thickness in mm, 0.1 .. 20.0, got number 9.2e+18");
  EXPECT_EQ(Catch([&] { root.At("s").NumberIn(0.1, 20, "a thickness in mm"); }).detail(),
            "expected a number (a thickness in mm, 0.1 .. 20.0), got string \"2\"");
  EXPECT_EQ(Catch([&] { root.At("n").IntIn(2, 200, "a count"); }).detail(),
            "expected a count, 2 .. 200, got integer 300");
  EXPECT_EQ(Catch([&] { root.At("f").IntIn(2, 200, "a count"); }).detail(),
            "expected an integer (a count, 2 .. 200), got number 1.5");
  EXPECT_EQ(root.At("f").NumberIn(1, 2, "x"), 1.5);
  EXPECT_EQ(root.At("n").IntIn(2, 300, "x"), 300);
}

}  // namespace
}  // namespace calbench
