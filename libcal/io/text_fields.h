// The fields of the text files people export and hand us (CSV logs and
// recordings, interferometer exports): trimming and case folding, the same
// for every reader.
#pragma once

#include <string>
#include <string_view>

namespace calbench {

// The field without leading and trailing blanks and the quotes a
// spreadsheet puts around it.
inline constexpr std::string_view kFieldPadding = " \t\r\n\"'";
std::string_view TrimField(std::string_view field, std::string_view padding = kFieldPadding);

// ASCII lower case (header names, units: "MM" is "mm"); other bytes unchanged.
std::string AsciiLower(std::string_view text);

}  // namespace calbench
