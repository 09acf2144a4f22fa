#include "libcal/marker/shape_calibration_document.h"

#include <gtest/gtest.h>

#include "libcal/io/document_error.h"
#include "tests/libcal/marker/marker_fixtures.h"

namespace calbench {
namespace {

Provenance TestProvenance() {
  Provenance p;
  p.tool = "shape_calibration_document_test";
  p.tool_version = "0";
  p.git_hash = "unknown";
  p.utc_time = "2026-12-15T05:00:00Z";
  p.operator_name = "test";
  p.host = "test";
  return p;
}

// Four locations with distinct, non-round coefficients (so a lost digit or
// a swapped member shows).
ShapeCalibration MakeCalibration(const std::string& shape,
                                 ShapeInterpolation interpolation = ShapeInterpolation::kAffineTrendPlusInverseDistance) {
  const MarkerShape design = testing::LoadMarker(shape);
  const MarkerLocation where[4] = {{0, 50, 0.5}, {10.25, 50, 0.5}, {0, 61.5, 0.5}, {0, 50, 1.0471975511965976}};
  std::vector<LocationCorrection> corrections;
  for (int m = 0; m < 4; ++m) {
    LocationCorrection c;
    c.where = where[m];
    for (int i = 0; i < design.ridges(); ++i) {
      c.ridges.push_back(RidgeCurve{{0.0123 * (m + 1) * (i - 1)}, {0.0217 * m + 0.1 / 3, -0.004}, {-0.031 * i}});
    }
    c.theta_error = RidgeCurve{{0.00113 * m}, {0.002 / 7}, {}};
    c.t_error = RidgeCurve{{0}, {}, {0.01 * m + 1.0 / 9}};
    c.order = 2, c.theta_order = 1, c.t_order = 1;
    c.cv_rms = 0.1 + m / 1000.0, c.theta_cv_rms = 0.07, c.t_cv_rms = 0.05;
    corrections.push_back(c);
  }
  return ShapeCalibration(design, corrections, 37.5, interpolation);
}

void ExpectSameCurve(const RidgeCurve& a, const RidgeCurve& b) {
  EXPECT_EQ(a.poly, b.poly);
  EXPECT_EQ(a.cos, b.cos);
  EXPECT_EQ(a.sin, b.sin);
}

TEST(ShapeCalibrationDocument, RoundTripsEveryNumberForContinuousAndDiscontinuousDesigns) {
  for (const std::string shape : {"stoll2012-example2", "stoll2012-example3"}) {
    const ShapeCalibration cal = MakeCalibration(shape);
    const CalibrationDocument doc = ShapeCalibrationToDocument(cal, TestProvenance());
    const ShapeCalibration back =
        ShapeCalibrationFromDocument(ParseDocument(SerializeDocument(doc), "cal.json"), "cal.json");
    EXPECT_EQ(back.mm_per_radian(), cal.mm_per_radian());
    EXPECT_EQ(back.nominal().Discontinuities(), cal.nominal().Discontinuities());
    ASSERT_EQ(back.corrections().size(), cal.corrections().size());
    for (std::size_t m = 0; m < cal.corrections().size(); ++m) {
      const LocationCorrection &a = cal.corrections()[m], &b = back.corrections()[m];
      EXPECT_EQ(a.where.x, b.where.x);
      EXPECT_EQ(a.where.z, b.where.z);
      EXPECT_EQ(a.where.phi, b.where.phi);
      for (std::size_t i = 0; i < a.ridges.size(); ++i) ExpectSameCurve(a.ridges[i], b.ridges[i]);
      ExpectSameCurve(a.theta_error, b.theta_error);
      ExpectSameCurve(a.t_error, b.t_error);
      EXPECT_EQ(a.order, b.order);
      EXPECT_EQ(a.cv_rms, b.cv_rms);
    }
    // The tracker's view: the corrected shape at a new location is the same.
    const MarkerLocation q{3, 55, 0.7};
    for (double theta : {0.2, 2.5, 4.9}) {
      EXPECT_EQ(back.CorrectedShape(q).Value(theta), cal.CorrectedShape(q).Value(theta)) << shape;
    }
  }
}

// The interpolation is part of the calibration: a tracker must carry the
// correction between the locations as the calibration did.
TEST(ShapeCalibrationDocument, KeepsTheInterpolationAndReadsTheFirstDocumentsAsEquation38) {
  const MarkerLocation q{3, 55, 0.7};
  for (ShapeInterpolation i : {ShapeInterpolation::kInverseDistance, ShapeInterpolation::kAffineTrendPlusInverseDistance}) {
    const ShapeCalibration cal = MakeCalibration("stoll2012-example2", i);
    const CalibrationDocument doc = ShapeCalibrationToDocument(cal, TestProvenance());
    EXPECT_EQ(doc.results.at("interpolation"), std::string(ToString(i)));
    const ShapeCalibration back =
        ShapeCalibrationFromDocument(ParseDocument(SerializeDocument(doc), "cal.json"), "cal.json");
    EXPECT_EQ(back.interpolation(), i);
    EXPECT_EQ(back.CorrectionAt(q).ridges[1].cos, cal.CorrectionAt(q).ridges[1].cos);
  }
  CalibrationDocument first = ShapeCalibrationToDocument(MakeCalibration("stoll2012-example2"), TestProvenance());
  first.results.erase("interpolation");
  EXPECT_EQ(ShapeCalibrationFromDocument(first, "cal.json").interpolation(), ShapeInterpolation::kInverseDistance);
  first.results["interpolation"] = "kriging";
  try {
    ShapeCalibrationFromDocument(first, "cal.json");
    ADD_FAILURE() << "no error";
  } catch (const DocumentError& e) {
    EXPECT_EQ(e.pointer(), "/results/interpolation");
  }
}

TEST(ShapeCalibrationDocument, ADocumentOfAnotherKindOrWithAMissingMemberIsNamed) {
  CalibrationDocument doc = ShapeCalibrationToDocument(MakeCalibration("stoll2012-example2"), TestProvenance());
  doc.results["locations"][1].erase("ridges");
  try {
    ShapeCalibrationFromDocument(doc, "cal.json");
    ADD_FAILURE() << "no error";
  } catch (const DocumentError& e) {
    EXPECT_EQ(e.file(), "cal.json");
    EXPECT_EQ(e.pointer(), "/results/locations/1");
    EXPECT_NE(std::string(e.what()).find("ridges"), std::string::npos) << e.what();
  }
  doc.kind = DocumentKind::kAxisTest;
  EXPECT_THROW(ShapeCalibrationFromDocument(doc, "cal.json"), DocumentError);
}

}  // namespace
}  // namespace calbench
