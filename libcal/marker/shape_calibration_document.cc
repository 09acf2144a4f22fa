#include "libcal/marker/shape_calibration_document.h"

#include "libcal/io/document_error.h"

namespace calbench {
namespace {

constexpr int kMaxOrder = 64;  // a fixture's harmonics limit

LocationCorrection ReadLocation(const JsonNode& node, int ridges) {
  LocationCorrection c;
  c.where.x = node.At("x").NumberIn(-1e4, 1e4, "an image coordinate x in mm");
  c.where.z = node.At("z").NumberIn(-1e4, 1e4, "an image coordinate z in mm");
  c.where.phi = node.At("phi").NumberIn(-7, 7, "a pitch in radians");
  const JsonNode r = node.At("ridges");
  r.ArraySize(static_cast<std::size_t>(ridges));
  for (int i = 0; i < ridges; ++i) c.ridges.push_back(RidgeCurveFromJson(r.At(static_cast<std::size_t>(i))));
  c.theta_error = RidgeCurveFromJson(node.At("theta_error"));
  c.t_error = RidgeCurveFromJson(node.At("t_error"));
  c.order = node.At("order").IntIn(0, kMaxOrder, "a Fourier order");
  c.theta_order = node.At("theta_order").IntIn(0, kMaxOrder, "a Fourier order");
  c.t_order = node.At("t_order").IntIn(0, kMaxOrder, "a Fourier order");
  c.cv_rms = node.At("cv_rms").NonNegativeNumber();
  c.theta_cv_rms = node.At("theta_cv_rms").NonNegativeNumber();
  c.t_cv_rms = node.At("t_cv_rms").NonNegativeNumber();
  // The robust fit's statistics (absent in documents written before it).
  if (const auto v = node.Find("frames")) c.frames = v->IntIn(0, 1 << 30, "a frame count");
  if (const auto v = node.Find("rejected_frames")) c.rejected_frames = v->IntIn(0, c.frames, "a frame count");
  if (const auto v = node.Find("ridge_noise_mm")) c.ridge_noise_mm = v->NonNegativeNumber();
  return c;
}

nlohmann::json WriteLocation(const LocationCorrection& c) {
  nlohmann::json ridges = nlohmann::json::array();
  for (const RidgeCurve& r : c.ridges) ridges.push_back(RidgeCurveToJson(r));
  return {{"x", c.where.x},
          {"z", c.where.z},
          {"phi", c.where.phi},
          {"ridges", std::move(ridges)},
          {"theta_error", RidgeCurveToJson(c.theta_error)},
          {"t_error", RidgeCurveToJson(c.t_error)},
          {"order", c.order},
          {"cv_rms", c.cv_rms},
          {"theta_order", c.theta_order},
          {"theta_cv_rms", c.theta_cv_rms},
          {"t_order", c.t_order},
          {"t_cv_rms", c.t_cv_rms},
          {"frames", c.frames},
          {"rejected_frames", c.rejected_frames},
          {"ridge_noise_mm", c.ridge_noise_mm}};
}

}  // namespace

CalibrationDocument ShapeCalibrationToDocument(const ShapeCalibration& calibration, Provenance provenance) {
  CalibrationDocument doc;
  doc.kind = DocumentKind::kMarkerShape;
  nlohmann::json locations = nlohmann::json::array();
  for (const LocationCorrection& c : calibration.corrections()) locations.push_back(WriteLocation(c));
  doc.results = {{"nominal_shape", MarkerShapeToJson(calibration.nominal(), "the nominal (designed) shape")},
                 {"mm_per_radian", calibration.mm_per_radian()},
                 {"interpolation", std::string(ToString(calibration.interpolation()))},
                 {"locations", std::move(locations)}};
  doc.provenance = std::move(provenance);
  return doc;
}

ShapeCalibration ShapeCalibrationFromDocument(const CalibrationDocument& document, const std::string& source) {
  const nlohmann::json root{{"kind", std::string(ToString(document.kind))}, {"results", document.results}};
  const JsonNode top(root, source);
  if (document.kind != DocumentKind::kMarkerShape) top.At("kind").FailExpected("\"marker-shape\"");
  const JsonNode results = top.At("results");
  MarkerShape nominal = MarkerShapeFromJson(results.At("nominal_shape"));
  const double w = results.At("mm_per_radian").PositiveNumber();
  // Absent in the first documents, which interpolated by eq. (38) alone.
  ShapeInterpolation interpolation = ShapeInterpolation::kInverseDistance;
  if (auto name = results.Find("interpolation")) {
    const auto known = ShapeInterpolationFromString(name->String());
    if (!known) name->FailExpected("\"eq38\" or \"affine-trend+eq38\"");
    interpolation = *known;
  }
  const JsonNode locations = results.At("locations");
  std::vector<LocationCorrection> corrections;
  for (std::size_t m = 0; m < locations.ArraySize(); ++m) {
    corrections.push_back(ReadLocation(locations.At(m), nominal.ridges()));
  }
  return ShapeCalibration(std::move(nominal), std::move(corrections), w, interpolation);
}

}  // namespace calbench
