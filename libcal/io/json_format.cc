#include "libcal/io/json_format.h"

#include <algorithm>
#include <string>
#include <vector>

namespace calbench {
namespace {

using Json = nlohmann::json;

bool IsFlat(const Json& array) {
  return std::none_of(array.begin(), array.end(), [](const Json& v) { return v.is_structured(); });
}

std::vector<std::string> OrderedKeys(const Json& object, std::span<const std::string_view> order) {
  std::vector<std::string> keys;
  for (const auto& [key, unused] : object.items()) keys.push_back(key);
  const auto rank = [&](const std::string& key) {
    return std::size_t(std::find(order.begin(), order.end(), key) - order.begin());
  };
  // object.items() is already alphabetical; stable_sort keeps that among
  // keys of equal rank (the unlisted ones).
  std::stable_sort(keys.begin(), keys.end(),
                   [&](const std::string& a, const std::string& b) { return rank(a) < rank(b); });
  return keys;
}

void Write(const Json& value, std::span<const std::string_view> order, int indent, std::string* out) {
  const std::string pad(std::size_t(indent + 2), ' ');
  const std::string close_pad(std::size_t(indent), ' ');
  if (value.is_object() && !value.empty()) {
    *out += "{\n";
    const std::vector<std::string> keys = OrderedKeys(value, order);
    for (std::size_t i = 0; i < keys.size(); ++i) {
      *out += pad + Json(keys[i]).dump() + ": ";
      Write(value.at(keys[i]), order, indent + 2, out);
      *out += i + 1 < keys.size() ? ",\n" : "\n";
    }
    *out += close_pad + "}";
  } else if (value.is_array() && !value.empty() && !IsFlat(value)) {
    *out += "[\n";
    for (std::size_t i = 0; i < value.size(); ++i) {
      *out += pad;
      Write(value[i], order, indent + 2, out);
      *out += i + 1 < value.size() ? ",\n" : "\n";
    }
    *out += close_pad + "]";
  } else if (value.is_array()) {
    *out += "[";
    for (std::size_t i = 0; i < value.size(); ++i) *out += (i ? ", " : "") + value[i].dump();
    *out += "]";
  } else {
    *out += value.dump();  // scalars, {} and []
  }
}

}  // namespace

std::string FormatJson(const Json& value, std::span<const std::string_view> key_order) {
  std::string out;
  Write(value, key_order, 0, &out);
  return out + "\n";
}

}  // namespace calbench
