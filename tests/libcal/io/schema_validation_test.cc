#include "libcal/io/schema_validation.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"
#include "tests/libcal/io/sample_document.h"

namespace calbench {
namespace {

using ::testing::HasSubstr;
using Json = nlohmann::json;

DocumentError Violation(const Json& document, const Json& schema) {
  try {
    ValidateAgainstSchema(document, schema, "doc.json");
  } catch (const DocumentError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted " << document.dump();
  return DocumentError("", "", "");
}

const Json kSchema = Json::parse(R"({
  "$schema": "http://json-schema.org/draft-07/schema#",
  "type": "object",
  "required": ["points"],
  "properties": {
    "unit": {"const": "mm", "description": "length unit"},
    "points": {"type": "array", "items": {"$ref": "#/definitions/point"}}
  },
  "definitions": {
    "point": {"type": "array", "minItems": 3, "maxItems": 3, "items": {"type": "number"}}
  }
})");

TEST(SchemaValidation, AcceptsValidDocument) {
  EXPECT_NO_THROW(ValidateAgainstSchema(Json::parse(R"({"unit": "mm", "points": [[1, 2, 3]]})"),
                                        kSchema, "doc.json"));
}

TEST(SchemaValidation, ReportsDeepestLocationThroughRefs) {
  const DocumentError e = Violation(Json::parse(R"({"points": [[1, 2, 3], [4, "5", 6]]})"), kSchema);
  EXPECT_EQ(e.file(), "doc.json");
  EXPECT_EQ(e.pointer(), "/points/1/1");
  EXPECT_THAT(e.detail(), HasSubstr("expected type \"number\""));
  EXPECT_THAT(e.detail(), HasSubstr("got string \"5\""));
}

TEST(SchemaValidation, ExplainsConstWithDescription) {
  const DocumentError e = Violation(Json::parse(R"({"unit": "m", "points": []})"), kSchema);
  EXPECT_EQ(e.pointer(), "/unit");
  EXPECT_THAT(e.detail(), HasSubstr("expected \"mm\" (length unit)"));
}

TEST(SchemaValidation, ReportsArraySizeAndMissingMembers) {
  EXPECT_THAT(Violation(Json::parse(R"({"points": [[1, 2]]})"), kSchema).detail(),
              HasSubstr("got an array of 2 elements"));
  const DocumentError missing = Violation(Json::object(), kSchema);
  EXPECT_EQ(missing.pointer(), "");
  EXPECT_THAT(missing.detail(), HasSubstr("points"));
}

TEST(SchemaValidation, StrongTypesRejectNumericStrings) {
  EXPECT_EQ(Violation(Json::parse(R"({"points": [["1", 2, 3]]})"), kSchema).pointer(), "/points/0/0");
}

TEST(SchemaValidation, EmbeddedSchemaIsThePublishedFile) {
  // The library must validate against exactly what is installed in
  // share/calbench; a stale embed would accept what the docs forbid.
  std::ifstream in(std::string(CALBENCH_SOURCE_DIR) + "/libcal/io/calibration-document.schema.json");
  ASSERT_TRUE(in);
  const Json published = Json::parse(in);
  EXPECT_EQ(Json::parse(CalibrationDocumentSchemaText()), published);
  EXPECT_EQ(published["$schema"], "http://json-schema.org/draft-07/schema#");
}

TEST(SchemaValidation, SampleDocumentPassesTheSchema) {
  EXPECT_NO_THROW(ValidateCalibrationDocumentSchema(ToJson(::calbench::testing::SampleDocument()), "s"));
}

TEST(SchemaValidation, SchemaAloneRejectsWrongUnit) {
  // The schema itself, not only the C++ reader, carries the unit rule, so
  // third-party readers validating with the published file get it too.
  Json doc = ToJson(::calbench::testing::SampleDocument());
  doc["units"]["length"] = "cm";
  try {
    ValidateCalibrationDocumentSchema(doc, "x.json");
    FAIL();
  } catch (const DocumentError& e) {
    EXPECT_EQ(e.pointer(), "/units/length");
  }
}

TEST(SchemaValidation, InvalidSchemaIsAnErrorNotAnAbort) {
  const Json bad_schema = Json::parse(R"({"$ref": "#/definitions/nowhere"})");
  EXPECT_ANY_THROW(ValidateAgainstSchema(Json::object(), bad_schema, "doc.json"));
}

}  // namespace
}  // namespace calbench
