// Errors for every JSON file calbench reads (calibration documents, fixtures)
// and a small checked accessor that produces them.
//
// The contract: an error always names the file, the JSON Pointer (RFC 6901)
// of the offending value and what was expected, so that a user can fix a file
// without reading the code, e.g.
//
//   cal.json: /transforms/0/matrix/1/2: expected a number, got "x"
#pragma once

#include <initializer_list>
#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace calbench {

// A file could not be read, parsed or validated. what() is the full message
// "<file>: <pointer>: <detail>"; the parts are also available separately so
// that tests and GUIs do not have to parse the message.
class DocumentError : public std::runtime_error {
 public:
  // pointer is a JSON Pointer; "" (the document root) is shown as "<root>".
  DocumentError(std::string file, std::string pointer, std::string detail);

  const std::string& file() const { return file_; }
  const std::string& pointer() const { return pointer_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string file_;
  std::string pointer_;
  std::string detail_;
};

// Escapes one reference token of a JSON Pointer ("~" -> "~0", "/" -> "~1").
std::string EscapePointerToken(std::string_view token);

// A short rendering of a value for error messages ("x" quoted, long arrays
// and objects elided), so a message stays one readable line. Looks at no
// more of the value than it shows, so it is cheap and safe on any value.
std::string DescribeValue(const nlohmann::json& value);

// The limits every JSON file calbench reads is held to. No calbench file
// comes near them (the deepest nests 6 levels, the longest string is ~500
// bytes, a splined lens's covariance is ~35 MB); they keep a corrupt or
// hostile file from exhausting the stack of the code that walks values
// recursively (copies, dump, schema validation, std::regex for "pattern")
// or the memory.
inline constexpr int kMaxJsonDepth = 64;                      // nested arrays/objects
inline constexpr std::size_t kMaxJsonStringBytes = 4096;      // any string or member name
inline constexpr std::uintmax_t kMaxJsonFileBytes = 128u << 20;  // 128 MiB

// Reads and parses a JSON file: the one way calbench reads JSON files.
// Throws DocumentError naming the file for an unreadable file, a file over
// kMaxJsonFileBytes and for malformed JSON (truncated, corrupt, trailing
// garbage, a number beyond a double such as 1e309, a duplicate member),
// with the line and column, the JSON Pointer reached so far and what to do.
// Nesting beyond kMaxJsonDepth and strings beyond kMaxJsonStringBytes are
// refused while parsing, before any value is built.
nlohmann::json ReadJsonFile(const std::string& path);

// Reads a whole file for a parser, refusing a directory, an unreadable file
// and a file over max_bytes (found after reading at most 64 KiB past it,
// so /dev/zero is refused too) with a DocumentError naming path;
// too_large_detail is that last error's text.
std::string ReadBoundedFile(const std::string& path, std::uintmax_t max_bytes,
                            const std::string& too_large_detail);

// Parses JSON text like ReadJsonFile; source names it in errors (a path, or
// "<memory>").
nlohmann::json ParseJsonText(std::string_view text, const std::string& source);

// The JSON Pointer of a path of member names / array indices (unescaped).
std::string ToJsonPointer(const std::vector<std::string>& path);

// Calls visit(path, v) for value and every value inside it, parents first,
// without recursion (safe on any depth); path holds the member names and
// array indices (unescaped) that lead from value to v. The children of v
// are visited only if visit returns true.
using JsonVisitor =
    std::function<bool(const std::vector<std::string>& path, const nlohmann::json& v)>;
void ForEachJsonValue(const nlohmann::json& value, const JsonVisitor& visit);

// Throws DocumentError (source, the JSON Pointer) at the first place where
// value, walked without recursion, breaks kMaxJsonDepth or
// kMaxJsonStringBytes. Parsed values meet them already; this is for values
// built in memory before they reach recursive code (copies, schema
// validation). pointer is where value will sit in its file ("" for the
// root): it prefixes the error's pointer and counts towards the depth.
void CheckJsonLimits(const nlohmann::json& value, const std::string& source,
                     const std::string& pointer = "");

// A read-only view of one JSON value that knows where it is (file and JSON
// Pointer), so every accessor can throw a precise DocumentError. It does not
// own the value: the json it was made from must outlive it.
//
//   JsonNode root(json, "board.json");
//   int cols = root.At("inner_corners").At("cols").PositiveInt();
class JsonNode {
 public:
  JsonNode(const nlohmann::json& value, std::string file, std::string pointer = "");

  const nlohmann::json& value() const { return *value_; }
  const std::string& file() const { return file_; }
  const std::string& pointer() const { return pointer_; }

  // A required object member; throws if this is not an object or the member
  // is missing.
  JsonNode At(std::string_view key) const;
  // An optional object member (nullopt when absent; throws if not an object).
  std::optional<JsonNode> Find(std::string_view key) const;
  // An array element; throws if out of range or not an array.
  JsonNode At(std::size_t index) const;
  // The size of an array; with expected_size, throws unless it matches.
  std::size_t ArraySize(std::optional<std::size_t> expected_size = std::nullopt) const;
  // Throws unless this is an object; used before iterating members.
  void RequireObject() const;

  // Typed reads; each throws DocumentError naming the expectation.
  std::string String() const;
  std::string NonEmptyString() const;
  bool Bool() const;
  double Number() const;          // any finite JSON number
  double PositiveNumber() const;  // > 0
  double NonNegativeNumber() const;
  long long Integer() const;      // a JSON integer (1.0 is not accepted)
  int PositiveInt() const;        // 1 .. INT_MAX
  // A number in [lo, hi]; what names the quantity with its unit, e.g.
  // "a square size in mm": "expected a square size in mm, 0.1 .. 1000, got
  // number 9.2e+18". For physical quantities, so that a typo or a unit slip
  // is refused where it is written rather than found later in a solver.
  double NumberIn(double lo, double hi, const std::string& what) const;
  // An integer in [lo, hi], likewise.
  int IntIn(int lo, int hi, const std::string& what) const;

  // Throws DocumentError at this node: "<file>: <pointer>: <detail>".
  [[noreturn]] void Fail(const std::string& detail) const;
  // Fail("expected <what>, got <value>").
  [[noreturn]] void FailExpected(const std::string& what) const;

 private:
  const nlohmann::json* value_;
  std::string file_;
  std::string pointer_;
};

// An object whose members are all in `allowed`: every calbench file refuses
// an unknown member, so that a typo never falls back to a default silently.
// Fails on the first other member: "unexpected member "x" (a typo?);
// allowed: a, b, c".
void CheckMembers(const JsonNode& node, std::initializer_list<std::string_view> allowed);

}  // namespace calbench
