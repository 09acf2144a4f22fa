#include "libcal/io/text_fields.h"

namespace calbench {

std::string_view TrimField(std::string_view field, std::string_view padding) {
  const std::size_t b = field.find_first_not_of(padding);
  if (b == std::string_view::npos) return {};
  return field.substr(b, field.find_last_not_of(padding) - b + 1);
}

std::string AsciiLower(std::string_view text) {
  std::string out(text);
  for (char& c : out) {
    if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
  }
  return out;
}

}  // namespace calbench
