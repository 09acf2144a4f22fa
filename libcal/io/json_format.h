// Human-friendly JSON text for files people read and diff.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <span>
#include <string_view>

namespace calbench {

// Pretty-prints value with 2-space indentation, except that an array whose
// elements are all scalars goes on one line, so a 4x4 matrix is four lines,
// not twenty-four. Object members are ordered by their position in
// key_order (members not listed follow, alphabetically), so a document
// starts with its version and kind rather than with whatever sorts first.
// Numbers are printed exactly as nlohmann::json::dump prints them (shortest
// round-trip form), so parsing the text gives back identical doubles.
// Ends with a newline.
std::string FormatJson(const nlohmann::json& value, std::span<const std::string_view> key_order = {});

}  // namespace calbench
