// The sensitivity study's trends (Najafi et al. 2015, Fig. 12), asserted in
// direction. Noise curves: 400 seeded trials per value, so each RMS is
// known to ~3.5 % (1/sqrt(2 n)); every asserted step is >= 15 %.
#include "libcal/needle/sensitivity.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include "libcal/needle/needle_pose.h"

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
// image plane). No faithful reading of the set-up gives that; this study
// (the paper's metric: the intersection with the image plane) is least at
// 25 deg and largest at 65 deg. Why, in three steps:
//  1. The pose of a collinear point set with known spacings: within the
//     plane of the camera centre and the needle, u(s) = f s sin(psi) /
//     (Z + s cos(psi)) for an edge s along the needle, psi its angle to the
//     ray, Z the distance. To first order a change of psi is a change of Z
//     (du/dpsi = f s (Z cos(psi) + s) / D^2, whose f s Z cos(psi) / D^2 part
//     is du/dZ times -Z cot(psi)); only the second-order term f s^2 / D^2
//     tells psi apart, at every psi, fronto-parallel included. So the
//     direction error is sigma Z^2 / (f L^2) and hardly depends on psi:
//     DirectionErrorHardlyDependsOnTheAngleToTheOpticalAxis below.
//  2. A camera fixed to the transducer sees the needle swing away as the
//     tilt grows (the needle pivots about the target): in this geometry the
//     middle edge is 32 mm from the camera at 15 deg, 40 mm at 45 deg,
//     61 mm at 65 deg, so the direction error grows 1.0 -> 1.7 -> 3.3 deg,
//     and the lever from the edges to the target, depth / cos(tilt) + the
//     edges' height above the skin, grows 41 -> 48 -> 67 mm.
//  3. The intersection with the image plane is ill-conditioned at small
//     tilt (1 / sin(tilt)), which makes 15 deg worse than 25 deg.
// Even with the camera moved along to keep the edges 40 mm away and the
// lever fixed, the error is flat from 45 to 65 deg (1.52 / 1.52 / 1.57 mm),
// not least at 65 deg. The assertion records what the model gives, so that
// a change of the pose or the geometry that moves the minimum is noticed.
TEST_F(SensitivityStudy, TiltErrorIsLeastAtAModerateTilt) {
  const std::vector<double> tilt = Curve("tilt");  // 15, 25, ..., 65 deg
  ASSERT_EQ(tilt.size(), 6u);
  const size_t least = std::min_element(tilt.begin(), tilt.end()) - tilt.begin();
  EXPECT_GE(least, 1u);
  EXPECT_LE(least, 3u);
  EXPECT_EQ(std::max_element(tilt.begin(), tilt.end()) - tilt.begin(), 5);
  // Not noise: 65 deg is several times the least (5.8 vs 0.7 mm).
  EXPECT_GT(tilt[5], 3 * tilt[least]);
}

// RMS direction error (deg) of the closed form for 3 edges 10 mm apart,
// centred on the optical axis at distance_mm, the needle at angle_deg to
// the optical axis, sigma 2.5 px: step 1 of the derivation above.
double DirectionErrorDeg(double distance_mm, double angle_deg, int trials) {
  const LensModel lens = SensitivityPinholeCamera();
  const double a = angle_deg * M_PI / 180;
  const Eigen::Vector3d u(std::sin(a), 0, std::cos(a));
  std::vector<Eigen::Vector2d> clean;
  for (double s : {-10.0, 0.0, 10.0}) clean.push_back(lens.Project(Eigen::Vector3d(0, 0, distance_mm) + s * u));
  std::mt19937_64 rng(2015);
  std::normal_distribution<double> noise(0, 2.5);
  double sum_sq = 0;
  for (int t = 0; t < trials; ++t) {
    std::vector<Eigen::Vector2d> q = clean;
    for (Eigen::Vector2d& x : q) x += Eigen::Vector2d(noise(rng), noise(rng));
    const Eigen::Vector3d d = SolveNeedlePose(lens, q, NeedleMarkings::Equal(3, 10, 0)).Line().direction.normalized();
    const double angle = std::acos(std::min(1.0, std::abs(d.dot(u))));
    sum_sq += angle * angle;
  }
  return std::sqrt(sum_sq / trials) * 180 / M_PI;
}

// 2000 trials: each RMS to ~1.6 %. Measured: 1.75 deg at 40 deg, 1.67 deg
// at 90 deg (40 mm); 3.37 deg at 90 deg, 57 mm (Z^2: (57/40)^2 = 2.03).
TEST(Sensitivity, DirectionErrorHardlyDependsOnTheAngleToTheOpticalAxis) {
  const double oblique = DirectionErrorDeg(40, 40, 2000);
  const double fronto_parallel = DirectionErrorDeg(40, 90, 2000);
  const double farther = DirectionErrorDeg(57, 90, 2000);
  EXPECT_NEAR(fronto_parallel / oblique, 1.0, 0.1);
  EXPECT_NEAR(farther / fronto_parallel, std::pow(57.0 / 40.0, 2), 0.2);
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
