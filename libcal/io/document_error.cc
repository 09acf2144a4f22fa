#include "libcal/io/document_error.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <vector>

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

namespace {

// Appends a compact rendering of v until out holds more than budget
// characters; nesting deeper than a few levels is shown as [...] / {...},
// so the recursion is bounded whatever v is.
void AppendPreview(const nlohmann::json& v, int depth, std::size_t budget, std::string* out) {
  if (!v.is_structured()) {
    *out += v.dump();
    return;
  }
  const bool array = v.is_array();
  if (depth >= 3 && !v.empty()) {
    *out += array ? "[...]" : "{...}";
    return;
  }
  *out += array ? '[' : '{';
  for (auto it = v.begin(); it != v.end() && out->size() <= budget; ++it) {
    if (it != v.begin()) *out += ',';
    if (!array) *out += nlohmann::json(it.key()).dump() + ':';
    AppendPreview(*it, depth + 1, budget, out);
  }
  *out += array ? ']' : '}';
}

// "line 3, column 14" of the byte at offset (0-based) in text.
std::string LineAndColumn(std::string_view text, std::size_t offset) {
  offset = std::min(offset, text.size());
  const std::string_view before = text.substr(0, offset);
  const std::size_t line = 1 + std::size_t(std::count(before.begin(), before.end(), '\n'));
  const std::size_t line_start = before.rfind('\n');
  const std::size_t column = offset - (line_start == std::string_view::npos ? 0 : line_start + 1) + 1;
  return "line " + std::to_string(line) + ", column " + std::to_string(column);
}

// nlohmann's reason without its "[json.exception...] parse error at line
// 1, column 12: " prefix (we say where ourselves, with the file).
std::string Reason(const std::string& what) {
  if (const std::size_t column = what.find(", column "); column != std::string::npos) {
    if (const std::size_t colon = what.find(": ", column); colon != std::string::npos) {
      return what.substr(colon + 2);
    }
  }
  const std::size_t bracket = what.find("] ");
  return bracket == std::string::npos ? what : what.substr(bracket + 2);
}

const char* const kNotCalbench = "; no calbench file comes near this (a corrupt or hostile file?)";

// A SAX handler that builds the value like nlohmann's own DOM parser but
// refuses, while parsing, nesting beyond kMaxJsonDepth, strings beyond
// kMaxJsonStringBytes and duplicate members, and knows the JSON Pointer of
// the value being parsed, so every error names where it is.
class BoundedJsonBuilder final : public nlohmann::json_sax<nlohmann::json> {
 public:
  BoundedJsonBuilder(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  nlohmann::json& result() { return result_; }

  bool null() override { return Add(nullptr); }
  bool boolean(bool value) override { return Add(value); }
  bool number_integer(number_integer_t value) override { return Add(value); }
  bool number_unsigned(number_unsigned_t value) override { return Add(value); }
  bool number_float(number_float_t value, const string_t& /*text*/) override { return Add(value); }
  bool string(string_t& value) override {
    CheckLength(value, "a string");
    return Add(std::move(value));
  }
  bool binary(binary_t& value) override { return Add(nlohmann::json::binary(std::move(value))); }
  bool start_object(std::size_t /*elements*/) override { return Open(nlohmann::json::object()); }
  bool start_array(std::size_t /*elements*/) override { return Open(nlohmann::json::array()); }
  bool end_object() override { return Close(); }
  bool end_array() override { return Close(); }
  bool key(string_t& key) override {
    if (key.size() > kMaxJsonStringBytes) {  // named by its object: the pointer would be as long
      Fail(ContainerPointer(), "a member name of " + std::to_string(key.size()) + " bytes, longer than the " +
                                   std::to_string(kMaxJsonStringBytes) + " allowed" + kNotCalbench);
    }
    Container& object = open_.back();
    object.key = EscapePointerToken(key);
    if (object.value->contains(key)) {
      Fail(Pointer(), "duplicate member \"" + key + "\" (which one is meant?)");
    }
    object.raw_key = std::move(key);
    return true;
  }

  bool parse_error(std::size_t position, const std::string& last_token,
                   const nlohmann::detail::exception& e) override {
    // position is one past the last byte read.
    const std::size_t end = std::min<std::size_t>(position, text_.size());
    if (e.id == 406) {  // a number beyond a double: point at its start
      Fail(Pointer(), LineAndColumn(text_, end - std::min(end, last_token.size())) + ": the number " +
                          last_token + " is beyond the range of a double (+-1.8e308): fix the value");
    }
    if (position > text_.size()) {
      Fail(Pointer(), "not valid JSON: the text ends prematurely after " + std::to_string(text_.size()) +
                          " bytes (a truncated file? restore it, e.g. from its .bak copy)");
    }
    Fail(Pointer(), "not valid JSON at " + LineAndColumn(text_, end == 0 ? 0 : end - 1) + " (error at byte " +
                        std::to_string(position) + " of " + std::to_string(text_.size()) +
                        "): " + Reason(e.what()) + ": fix the file or restore it, e.g. from its .bak copy");
  }

 private:
  struct Container {
    nlohmann::json* value;
    std::string token;    // its pointer token in the parent ("" for the root)
    std::string key;      // objects: the last member name read, escaped
    std::string raw_key;  // and as written
  };

  // The pointer of the innermost open array or object.
  std::string ContainerPointer() const {
    std::string pointer;
    for (std::size_t i = 1; i < open_.size(); ++i) pointer += "/" + open_[i].token;
    return pointer;
  }
  // The pointer of the value being parsed now (the next array element, or
  // the member whose key was read last).
  std::string Pointer() const { return open_.empty() ? "" : ContainerPointer() + "/" + NextToken(); }
  std::string NextToken() const {
    const Container& parent = open_.back();
    return parent.value->is_array() ? std::to_string(parent.value->size()) : parent.key;
  }

  [[noreturn]] void Fail(const std::string& pointer, const std::string& detail) const {
    throw DocumentError(source_, pointer, detail);
  }

  void CheckLength(const std::string& s, const char* what) const {
    if (s.size() > kMaxJsonStringBytes) {
      Fail(Pointer(), std::string(what) + " of " + std::to_string(s.size()) + " bytes, longer than the " +
                          std::to_string(kMaxJsonStringBytes) + " allowed" + kNotCalbench);
    }
  }

  nlohmann::json* Insert(nlohmann::json value) {
    if (open_.empty()) {
      result_ = std::move(value);
      return &result_;
    }
    nlohmann::json& parent = *open_.back().value;
    if (parent.is_array()) {
      parent.push_back(std::move(value));
      return &parent.back();
    }
    nlohmann::json& slot = parent[open_.back().raw_key];
    slot = std::move(value);
    return &slot;
  }
  bool Add(nlohmann::json value) {
    Insert(std::move(value));
    return true;
  }
  bool Open(nlohmann::json container) {
    if (open_.size() >= std::size_t(kMaxJsonDepth)) {
      Fail(Pointer(), "nested deeper than " + std::to_string(kMaxJsonDepth) + " arrays/objects" +
                          kNotCalbench);
    }
    std::string token = open_.empty() ? "" : NextToken();
    nlohmann::json* value = Insert(std::move(container));
    open_.push_back({value, std::move(token), "", ""});
    return true;
  }
  bool Close() {
    open_.pop_back();
    return true;
  }

  std::string_view text_;
  const std::string& source_;
  nlohmann::json result_;
  std::vector<Container> open_;
};

}  // namespace

std::string DescribeValue(const nlohmann::json& value) {
  constexpr std::size_t kMaxChars = 60;
  std::string text;
  AppendPreview(value, 0, kMaxChars, &text);
  if (text.size() > kMaxChars) text = text.substr(0, kMaxChars - 3) + "...";
  return TypeName(value) + " " + text;
}

nlohmann::json ParseJsonText(std::string_view text, const std::string& source) {
  BoundedJsonBuilder builder(text, source);
  try {
    nlohmann::json::sax_parse(text.begin(), text.end(), &builder);
  } catch (const nlohmann::json::exception& e) {
    // The parser reports its errors through parse_error(); this is a last
    // resort so that no nlohmann message ever goes out without the file.
    throw DocumentError(source, "", std::string("not valid JSON: ") + e.what());
  }
  return std::move(builder.result());
}

std::string ReadBoundedFile(const std::string& path, std::uintmax_t max_bytes,
                            const std::string& too_large_detail) {
  // An ifstream "opens" a directory and then reads nothing, which would be
  // misreported as an empty (truncated) file.
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw DocumentError(path, "", "is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DocumentError(path, "", "cannot open file for reading");
  // Reads in chunks and stops one chunk past the limit, so that /dev/zero
  // or a huge file is refused without reading it all.
  std::string text;
  std::array<char, 1 << 16> chunk;
  while (in && text.size() <= max_bytes) {
    in.read(chunk.data(), std::streamsize(chunk.size()));
    text.append(chunk.data(), std::size_t(in.gcount()));
  }
  if (in.bad()) throw DocumentError(path, "", "read error");
  if (text.size() > max_bytes) throw DocumentError(path, "", too_large_detail);
  return text;
}

nlohmann::json ReadJsonFile(const std::string& path) {
  return ParseJsonText(
      ReadBoundedFile(path, kMaxJsonFileBytes,
                      "larger than the " + std::to_string(kMaxJsonFileBytes >> 20) +
                          " MiB a calbench JSON file may have (not a calbench file?)"),
      path);
}

std::string ToJsonPointer(const std::vector<std::string>& path) {
  std::string pointer;
  for (const std::string& token : path) pointer += "/" + EscapePointerToken(token);
  return pointer;
}

void ForEachJsonValue(const nlohmann::json& value, const JsonVisitor& visit) {
  struct Level {
    const nlohmann::json* container;
    nlohmann::json::const_iterator next;
    std::size_t index;  // of next
  };
  std::vector<Level> open;
  std::vector<std::string> path;
  const auto enter = [&](const nlohmann::json& v) {
    if (visit(path, v) && v.is_structured()) {
      open.push_back({&v, v.begin(), 0});
    } else if (!path.empty()) {
      path.pop_back();
    }
  };
  enter(value);
  while (!open.empty()) {
    Level& top = open.back();
    if (top.next == top.container->end()) {
      open.pop_back();
      if (!path.empty()) path.pop_back();
      continue;
    }
    const nlohmann::json& child = *top.next;
    path.push_back(top.container->is_array() ? std::to_string(top.index) : top.next.key());
    ++top.next;
    ++top.index;
    enter(child);  // may reallocate open: top is not used after this
  }
}

void CheckJsonLimits(const nlohmann::json& value, const std::string& source,
                     const std::string& pointer) {
  // The value's own depth in the file it will be part of.
  const std::size_t depth = std::size_t(std::count(pointer.begin(), pointer.end(), '/'));
  const auto fail = [&](const std::vector<std::string>& path, const std::string& detail) {
    throw DocumentError(source, pointer + ToJsonPointer(path), detail);
  };
  ForEachJsonValue(value, [&](const std::vector<std::string>& path, const nlohmann::json& v) {
    if (!path.empty() && path.back().size() > kMaxJsonStringBytes) {  // named by its object
      fail({path.begin(), path.end() - 1}, "a member name of " + std::to_string(path.back().size()) +
                                               " bytes, longer than the " + std::to_string(kMaxJsonStringBytes) +
                                               " allowed");
    }
    if (v.is_string() && v.get_ref<const std::string&>().size() > kMaxJsonStringBytes) {
      fail(path, "a string of " + std::to_string(v.get_ref<const std::string&>().size()) +
                     " bytes, longer than the " + std::to_string(kMaxJsonStringBytes) + " allowed");
    }
    if (v.is_structured() && depth + path.size() >= std::size_t(kMaxJsonDepth)) {
      fail(path, "nested deeper than " + std::to_string(kMaxJsonDepth) + " arrays/objects");
    }
    return true;
  });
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

void CheckMembers(const JsonNode& node, std::initializer_list<std::string_view> allowed) {
  node.RequireObject();
  for (const auto& [key, value] : node.value().items()) {
    if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
    std::string list;
    for (std::string_view k : allowed) list += (list.empty() ? "" : ", ") + std::string(k);
    node.At(key).Fail("unexpected member \"" + key + "\" (a typo?); allowed: " + list);
  }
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

namespace {

std::string RangeText(double lo, double hi) {
  const auto shortest = [](double x) { return nlohmann::json(x).dump(); };
  return shortest(lo) + " .. " + shortest(hi);
}

}  // namespace

double JsonNode::NumberIn(double lo, double hi, const std::string& what) const {
  if (!value_->is_number()) FailExpected("a number (" + what + ", " + RangeText(lo, hi) + ")");
  const double x = Number();
  if (!(x >= lo && x <= hi)) FailExpected(what + ", " + RangeText(lo, hi));
  return x;
}

int JsonNode::IntIn(int lo, int hi, const std::string& what) const {
  const std::string range = std::to_string(lo) + " .. " + std::to_string(hi);
  if (!value_->is_number_integer()) FailExpected("an integer (" + what + ", " + range + ")");
  const long long x = Integer();
  if (x < lo || x > hi) FailExpected(what + ", " + range);
  return int(x);
}

int JsonNode::PositiveInt() const {
  const long long x = Integer();
  if (x < 1 || x > INT_MAX) FailExpected("a positive integer");
  return static_cast<int>(x);
}

}  // namespace calbench
