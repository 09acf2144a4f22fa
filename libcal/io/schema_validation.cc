#include "libcal/io/schema_validation.h"

#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

#include <algorithm>
#include <vector>

#include "libcal/io/document_error.h"

namespace calbench {
namespace {

using Json = nlohmann::json;

// valijson reports a location as {"<root>", "[transforms]", "[0]", ...}.
std::vector<std::string> ContextTokens(const std::vector<std::string>& context) {
  std::vector<std::string> tokens;
  for (const std::string& part : context) {
    if (part.size() >= 2 && part.front() == '[' && part.back() == ']') {
      tokens.push_back(part.substr(1, part.size() - 2));
    }
  }
  return tokens;
}

// Follows local "$ref": "#/definitions/..." links (the only kind we publish).
const Json* Resolve(const Json& root, const Json* node) {
  for (int depth = 0; depth < 16 && node && node->is_object(); ++depth) {
    const auto ref = node->find("$ref");
    if (ref == node->end() || !ref->is_string()) return node;
    const std::string target = ref->get<std::string>();
    if (!target.starts_with("#")) return nullptr;
    const Json::json_pointer pointer(target.substr(1));
    if (!root.contains(pointer)) return nullptr;
    node = &root.at(pointer);
  }
  return node;
}

const Json* ChildSchema(const Json& schema, const std::string& token) {
  if (!schema.is_object()) return nullptr;
  if (auto p = schema.find("properties"); p != schema.end() && p->contains(token)) {
    return &p->at(token);
  }
  if (auto items = schema.find("items"); items != schema.end()) {
    if (items->is_object()) return &*items;
    const std::size_t index = std::strtoul(token.c_str(), nullptr, 10);
    if (items->is_array() && index < items->size()) return &(*items)[index];
  }
  if (auto extra = schema.find("additionalProperties");
      extra != schema.end() && extra->is_object()) {
    return &*extra;
  }
  return nullptr;
}

// The subschema that governs the value at tokens, or nullptr when the walk
// meets a construct it does not follow (then the message just has less help).
const Json* SchemaAt(const Json& root, const std::vector<std::string>& tokens) {
  const Json* node = Resolve(root, &root);
  for (const std::string& token : tokens) {
    if (!node) return nullptr;
    const Json* child = ChildSchema(*node, token);
    // A $ref's siblings (our descriptions) are kept: use the ref'd schema
    // for the walk but the description of the referring node.
    node = child ? Resolve(root, child) : nullptr;
  }
  return node;
}

void AppendConstraint(const Json& schema, const char* key, const std::string& label,
                      std::vector<std::string>* parts) {
  if (auto it = schema.find(key); it != schema.end()) parts->push_back(label + it->dump());
}

std::string Expectation(const Json& schema) {
  std::vector<std::string> parts;
  AppendConstraint(schema, "const", "", &parts);
  AppendConstraint(schema, "enum", "one of ", &parts);
  AppendConstraint(schema, "type", "type ", &parts);
  AppendConstraint(schema, "pattern", "matching ", &parts);
  AppendConstraint(schema, "maxLength", "maxLength ", &parts);
  AppendConstraint(schema, "minimum", ">= ", &parts);
  AppendConstraint(schema, "maximum", "<= ", &parts);
  AppendConstraint(schema, "minItems", "minItems ", &parts);
  AppendConstraint(schema, "maxItems", "maxItems ", &parts);
  AppendConstraint(schema, "required", "required members ", &parts);
  std::string out;
  for (const std::string& p : parts) out += (out.empty() ? "" : ", ") + p;
  // Short descriptions are hints for the user; long ones are prose for the
  // schema reader and would bury the message.
  constexpr std::size_t kMaxDescription = 160;
  if (auto d = schema.find("description");
      d != schema.end() && d->is_string() && d->get<std::string>().size() <= kMaxDescription) {
    out += (out.empty() ? "" : " ") + ("(" + d->get<std::string>() + ")");
  }
  return out;
}

std::string Detail(const valijson::ValidationResults::Error& error,
                   const std::vector<std::string>& tokens, const Json& document,
                   const Json& schema) {
  std::string description = error.description;
  if (!description.empty() && description.back() == '.') description.pop_back();
  std::string detail = "schema violation: " + description;
  if (const Json* sub = SchemaAt(schema, tokens)) {
    const std::string expected = Expectation(*sub);
    if (!expected.empty()) detail += "; expected " + expected;
  }
  const Json::json_pointer pointer(ToJsonPointer(tokens));
  if (!document.contains(pointer)) return detail;
  const Json& value = document.at(pointer);
  // An object's dump is noise; the missing or unexpected member is named
  // in the description already.
  if (value.is_array()) {
    detail += "; got an array of " + std::to_string(value.size()) + " elements";
  } else if (!value.is_object()) {
    detail += "; got " + DescribeValue(value);
  }
  return detail;
}

// std::regex, which valijson uses for "pattern", recurses once per
// character: ~50,000 characters overflow an 8 MiB stack, ~5,000 under
// AddressSanitizer. So a string governed by a pattern is held to the
// schema's maxLength for it, and never more than kMaxPatternInputBytes,
// before valijson runs.
constexpr std::size_t kMaxPatternInputBytes = 256;

void CheckPatternInputLengths(const Json& document, const Json& schema, const std::string& source) {
  ForEachJsonValue(document, [&](const std::vector<std::string>& path, const Json& v) {
    if (!v.is_string()) return true;
    const Json* sub = SchemaAt(schema, path);
    if (!sub || !sub->is_object() || !sub->contains("pattern")) return true;
    std::size_t limit = kMaxPatternInputBytes;
    if (auto max = sub->find("maxLength"); max != sub->end() && max->is_number_unsigned()) {
      limit = std::min(limit, max->get<std::size_t>());
    }
    const std::size_t size = v.get_ref<const std::string&>().size();
    if (size > limit) {
      throw DocumentError(source, ToJsonPointer(path),
                          "a string of " + std::to_string(size) + " bytes; expected at most " +
                              std::to_string(limit) + " (" + Expectation(*sub) + ")");
    }
    return true;
  });
}

}  // namespace

void ValidateAgainstSchema(const Json& document, const Json& schema, const std::string& source) {
  // valijson recurses per nesting level and per pattern-checked character
  // (see CheckPatternInputLengths); a document built in memory has not been
  // through the parser's limits, so all are checked here, before it runs.
  CheckJsonLimits(document, source);
  CheckPatternInputLengths(document, schema, source);
  valijson::Schema compiled;
  valijson::SchemaParser parser(valijson::SchemaParser::kDraft7);
  const valijson::adapters::NlohmannJsonAdapter schema_adapter(schema);
  parser.populateSchema(schema_adapter, compiled);

  valijson::Validator validator(valijson::Validator::kStrongTypes);
  valijson::ValidationResults results;
  const valijson::adapters::NlohmannJsonAdapter document_adapter(document);
  if (validator.validate(compiled, document_adapter, &results)) return;

  // valijson reports the violation and then each enclosing object/array that
  // failed because of it; the deepest location is the one to fix.
  const valijson::ValidationResults::Error* best = nullptr;
  for (const auto& error : results) {
    if (!best || error.context.size() > best->context.size()) best = &error;
  }
  const std::vector<std::string> tokens = ContextTokens(best->context);
  throw DocumentError(source, ToJsonPointer(tokens), Detail(*best, tokens, document, schema));
}

void ValidateCalibrationDocumentSchema(const Json& document, const std::string& source) {
  const Json schema = Json::parse(CalibrationDocumentSchemaText());
  ValidateAgainstSchema(document, schema, source);
}

}  // namespace calbench
