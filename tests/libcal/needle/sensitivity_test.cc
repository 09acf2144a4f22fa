// The sensitivity study's trends (Najafi et al. 2015, Fig. 12), asserted in
// direction. Noise curves: 400 seeded trials per value, so each RMS is
// known to ~3.5 % (1/sqrt(2 n)); every asserted step is >= 15 %.
#include "libcal/needle/sensitivity.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>

namespace calbench {
namespace {

class SensitivityStudy : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SensitivityOptions o;
    o.trials = 400;
    o.seed = 2015;
    rows_ = new std::vector<SensitivityRow>(RunSensitivityStudy(SensitivityPinholeCamera(), o));
  }
  static void TearDownTestSuite() { delete rows_; }

  static std::vector<double> Curve(const std::string& scenario) {
    std::vector<double> out;
    for (const SensitivityRow& r : *rows_) {
      if (r.scenario != scenario) continue;
      EXPECT_EQ(r.failures, 0) << scenario << " " << r.value;
      out.push_back(r.rms_error_mm);
    }
    return out;
  }

  static std::vector<SensitivityRow>* rows_;
};
std::vector<SensitivityRow>* SensitivityStudy::rows_ = nullptr;

void ExpectIncreasing(const std::vector<double>& v, double factor, const std::string& what) {
  for (size_t i = 0; i + 1 < v.size(); ++i) EXPECT_GT(v[i + 1], factor * v[i]) << what << " step " << i;
}

TEST_F(SensitivityStudy, ErrorGrowsWithDepth) {
  const std::vector<double> depth = Curve("depth");
  ASSERT_EQ(depth.size(), 5u);
  ExpectIncreasing(depth, 1.15, "depth");
}

TEST_F(SensitivityStudy, ErrorFallsWithMoreEdgePoints) {
  std::vector<double> points = Curve("points");
  ASSERT_EQ(points.size(), 5u);
  std::reverse(points.begin(), points.end());
  ExpectIncreasing(points, 1.15, "points (7 down to 3)");
}

// Fig. 12c: "fairly small variation" with yaw over +-30 deg.
TEST_F(SensitivityStudy, YawChangesTheErrorLittle) {
  const std::vector<double> yaw = Curve("yaw");
  ASSERT_EQ(yaw.size(), 5u);
  EXPECT_LT(*std::max_element(yaw.begin(), yaw.end()), 1.3 * *std::min_element(yaw.begin(), yaw.end()));
}

// Fig. 12e: a 1 deg error about the camera's y axis (beta) moves the target
// most, and every calibration error grows with depth (noiseless: exact
// numbers, so any increase is asserted).
TEST_F(SensitivityStudy, BetaRotationErrorDominatesAndGrowsWithDepth) {
  const std::vector<double> alpha = Curve("calibration-alpha");
  const std::vector<double> beta = Curve("calibration-beta");
  const std::vector<double> gamma = Curve("calibration-gamma");
  ASSERT_EQ(beta.size(), 5u);
  for (size_t i = 0; i < beta.size(); ++i) {
    EXPECT_GT(beta[i], 1.15 * alpha[i]) << "depth index " << i;
    EXPECT_GT(beta[i], 1.15 * gamma[i]) << "depth index " << i;
  }
  ExpectIncreasing(alpha, 1.0, "alpha");
  ExpectIncreasing(beta, 1.0, "beta");
  ExpectIncreasing(gamma, 1.0, "gamma");
  // The size: 1 deg at the camera-to-target distance (~50-90 mm) is 0.9-1.6 mm.
  EXPECT_GT(beta.front(), 0.5);
  EXPECT_LT(beta.back(), 3.0);
}

// Fig. 12b puts the least error at 65 deg (needle parallel to the camera's
// image plane). This study does not: with the edge points outside the skin
// the lever from the first edge to the target grows as depth / cos(tilt),
// and the closed form's direction error grows as the needle turns parallel
// to the image plane (the perspective cue to its out-of-plane angle
// weakens: ~1.4 deg at 40 deg to the optical axis, ~4.5 deg at 90 deg, 3
// points). The assertion records what the model gives, so that a change of
// the pose or the geometry that moves the minimum is noticed: the error
// falls from 15 deg (the intersection is ill-conditioned, 1/sin(tilt)),
// is least at a moderate tilt, and is largest at 65 deg.
TEST_F(SensitivityStudy, TiltErrorIsLeastAtAModerateTilt) {
  const std::vector<double> tilt = Curve("tilt");  // 15, 25, ..., 65 deg
  ASSERT_EQ(tilt.size(), 6u);
  const size_t least = std::min_element(tilt.begin(), tilt.end()) - tilt.begin();
  EXPECT_GE(least, 1u);
  EXPECT_LE(least, 3u);
  EXPECT_EQ(std::max_element(tilt.begin(), tilt.end()) - tilt.begin(), 5);
}

TEST(Sensitivity, SameSeedSameNumbers) {
  SensitivityOptions o;
  o.trials = 50;
  o.depths_mm = {20};
  o.tilts_deg = {45};
  o.yaws_deg = {0};
  o.point_counts = {3};
  const std::vector<SensitivityRow> a = RunSensitivityStudy(SensitivityPinholeCamera(), o);
  const std::vector<SensitivityRow> b = RunSensitivityStudy(SensitivityPinholeCamera(), o);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].rms_error_mm, b[i].rms_error_mm);
  // Noise 0 in the base case: the closed form is exact, the target error ~0.
  const RigidTransform T = SensitivityCameraPose(o.geometry, o.base);
  const SensitivityRow exact = EvaluateConfiguration(SensitivityPinholeCamera(), o.geometry, T, o.base, 0.0,
                                                     Eigen::Matrix3d::Identity(), 1, 0);
  EXPECT_LT(exact.rms_error_mm, 1e-9);
}

}  // namespace
}  // namespace calbench
