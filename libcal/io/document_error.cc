#include "libcal/io/document_error.h"

#include <climits>
#include <filesystem>
#include <cmath>
#include <fstream>
#include <sstream>

namespace calbench {
namespace {

std::string ShownPointer(const std::string& pointer) {
  return pointer.empty() ? "<root>" : pointer;
}

std::string TypeName(const nlohmann::json& v) {
  if (v.is_number_integer()) return "integer";
  if (v.is_number()) return "number";
  return v.type_name();
}

}  // namespace

DocumentError::DocumentError(std::string file, std::string pointer, std::string detail)
    : std::runtime_error(file + ": " + ShownPointer(pointer) + ": " + detail),
      file_(std::move(file)),
      pointer_(std::move(pointer)),
      detail_(std::move(detail)) {}

std::string EscapePointerToken(std::string_view token) {
  std::string out;
  for (char c : token) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

std::string DescribeValue(const nlohmann::json& value) {
  constexpr std::size_t kMaxChars = 60;
  std::string text = value.dump();
  if (text.size() > kMaxChars) text = text.substr(0, kMaxChars - 3) + "...";
  return TypeName(value) + " " + text;
}

nlohmann::json ParseJsonText(std::string_view text, const std::string& source) {
  try {
    return nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte is 1-based and points one past the end for a truncated file.
    const std::string where =
        e.byte > text.size()
            ? "the text ends prematurely after " + std::to_string(text.size()) + " bytes"
            : "error at byte " + std::to_string(e.byte) + " of " + std::to_string(text.size());
    throw DocumentError(source, "",
                        "not valid JSON (truncated or corrupt file?): " + where + ": " + e.what());
  }
}

nlohmann::json ReadJsonFile(const std::string& path) {
  // An ifstream "opens" a directory and then reads nothing, which would be
  // misreported as an empty (truncated) file.
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw DocumentError(path, "", "is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DocumentError(path, "", "cannot open file for reading");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw DocumentError(path, "", "read error");
  return ParseJsonText(buffer.str(), path);
}

JsonNode::JsonNode(const nlohmann::json& value, std::string file, std::string pointer)
    : value_(&value), file_(std::move(file)), pointer_(std::move(pointer)) {}

void JsonNode::Fail(const std::string& detail) const {
  throw DocumentError(file_, pointer_, detail);
}

void JsonNode::FailExpected(const std::string& what) const {
  Fail("expected " + what + ", got " + DescribeValue(*value_));
}

void JsonNode::RequireObject() const {
  if (!value_->is_object()) FailExpected("an object");
}

JsonNode JsonNode::At(std::string_view key) const {
  std::optional<JsonNode> member = Find(key);
  if (!member) Fail("missing required member \"" + std::string(key) + "\"");
  return *member;
}

std::optional<JsonNode> JsonNode::Find(std::string_view key) const {
  RequireObject();
  const auto it = value_->find(key);
  if (it == value_->end()) return std::nullopt;
  return JsonNode(*it, file_, pointer_ + "/" + EscapePointerToken(key));
}

JsonNode JsonNode::At(std::size_t index) const {
  const std::size_t size = ArraySize();
  if (index >= size) {
    Fail("expected at least " + std::to_string(index + 1) + " array elements, got " +
         std::to_string(size));
  }
  return JsonNode((*value_)[index], file_, pointer_ + "/" + std::to_string(index));
}

std::size_t JsonNode::ArraySize(std::optional<std::size_t> expected_size) const {
  if (!value_->is_array()) FailExpected("an array");
  const std::size_t size = value_->size();
  if (expected_size && size != *expected_size) {
    Fail("expected an array of " + std::to_string(*expected_size) + " elements, got " +
         std::to_string(size));
  }
  return size;
}

std::string JsonNode::String() const {
  if (!value_->is_string()) FailExpected("a string");
  return value_->get<std::string>();
}

std::string JsonNode::NonEmptyString() const {
  std::string s = String();
  if (s.empty()) FailExpected("a non-empty string");
  return s;
}

bool JsonNode::Bool() const {
  if (!value_->is_boolean()) FailExpected("true or false");
  return value_->get<bool>();
}

double JsonNode::Number() const {
  if (!value_->is_number()) FailExpected("a number");
  const double x = value_->get<double>();
  // JSON cannot encode inf/nan, but a huge integer can overflow to inf.
  if (!std::isfinite(x)) FailExpected("a finite number");
  return x;
}

double JsonNode::PositiveNumber() const {
  const double x = Number();
  if (!(x > 0)) FailExpected("a number > 0");
  return x;
}

double JsonNode::NonNegativeNumber() const {
  const double x = Number();
  if (!(x >= 0)) FailExpected("a number >= 0");
  return x;
}

long long JsonNode::Integer() const {
  if (value_->is_number_unsigned()) {
    if (value_->get<unsigned long long>() > static_cast<unsigned long long>(LLONG_MAX)) {
      FailExpected("an integer in range");
    }
    return value_->get<long long>();
  }
  if (!value_->is_number_integer()) FailExpected("an integer");
  return value_->get<long long>();
}

int JsonNode::PositiveInt() const {
  const long long x = Integer();
  if (x < 1 || x > INT_MAX) FailExpected("a positive integer");
  return static_cast<int>(x);
}

}  // namespace calbench
