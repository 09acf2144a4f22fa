// JSON-Schema (draft-07) validation with calbench's error messages.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <string_view>

namespace calbench {

// The text of libcal/io/calibration-document.schema.json, compiled into the
// library at build time so a deployed reader needs no data files.
std::string_view CalibrationDocumentSchemaText();

// Validates document against schema (both parsed JSON). On failure throws
// DocumentError for the most specific violation found: file = source, the
// JSON Pointer of the offending value, and a detail that says what the
// schema expects there (its const/enum/type/range and description) and what
// was found. document is first held to CheckJsonLimits (document_error.h),
// so that no value reaches valijson's recursion or std::regex that could
// overflow the stack. Throws std::runtime_error if schema itself is not a valid schema.
void ValidateAgainstSchema(const nlohmann::json& document, const nlohmann::json& schema,
                           const std::string& source);

// ValidateAgainstSchema with the embedded calibration-document schema.
void ValidateCalibrationDocumentSchema(const nlohmann::json& document,
                                       const std::string& source);

}  // namespace calbench
