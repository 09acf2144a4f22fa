// Errors for every JSON file calbench reads (calibration documents, fixtures)
// and a small checked accessor that produces them.
//
// The contract: an error always names the file, the JSON Pointer (RFC 6901)
// of the offending value and what was expected, so that a user can fix a file
// without reading the code, e.g.
//
//   cal.json: /transforms/0/matrix/1/2: expected a number, got "x"
#pragma once

#include <nlohmann/json.hpp>

#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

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
// and objects elided), so a message stays one readable line.
std::string DescribeValue(const nlohmann::json& value);

// Reads and parses a JSON file. Throws DocumentError naming the file for an
// unreadable file and for malformed JSON (truncated, corrupt, trailing
// garbage), with the byte offset nlohmann reports.
nlohmann::json ReadJsonFile(const std::string& path);

// Parses JSON text; source names it in errors (a path, or "<memory>").
nlohmann::json ParseJsonText(std::string_view text, const std::string& source);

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

  // Throws DocumentError at this node: "<file>: <pointer>: <detail>".
  [[noreturn]] void Fail(const std::string& detail) const;
  // Fail("expected <what>, got <value>").
  [[noreturn]] void FailExpected(const std::string& what) const;

 private:
  const nlohmann::json* value_;
  std::string file_;
  std::string pointer_;
};

}  // namespace calbench
