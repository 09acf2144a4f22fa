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
// most, grows with depth, and reaches ~1 mm at 60 mm. The calibration
// matrix takes image points to the camera, so its rotation error turns
// about the image origin: beta (the lateral axis) moves a target at depth D
// and tilt 45 deg by D cot(45) pi / 180, alpha (in the y-z plane, at 25 deg
// to the elevation axis) by D cos(25) pi / 180 laterally, gamma (the optical
// axis) by D sin(25) pi / 180. First order in the 1 deg; the exact
// (noiseless) numbers are within 4 % of it (beta also turns the line's
// tilt by the 1 deg: cot(44 deg) / cot(45 deg) = 1.035).
TEST_F(SensitivityStudy, BetaRotationErrorDominatesAndGrowsWithDepth) {
  const std::vector<double> alpha = Curve("calibration-alpha");
  const std::vector<double> beta = Curve("calibration-beta");
  const std::vector<double> gamma = Curve("calibration-gamma");
  ASSERT_EQ(beta.size(), 5u);
  const double degree = M_PI / 180;
  for (size_t i = 0; i < beta.size(); ++i) {
    const double depth = 10.0 * (i + 1);
    EXPECT_NEAR(beta[i], depth * degree, 0.04 * depth * degree) << "depth " << depth;
    EXPECT_NEAR(alpha[i], depth * std::cos(25 * degree) * degree, 0.04 * depth * degree) << "depth " << depth;
    EXPECT_NEAR(gamma[i], depth * std::sin(25 * degree) * degree, 0.04 * depth * degree) << "depth " << depth;
    EXPECT_GT(beta[i], 1.05 * alpha[i]) << "depth " << depth;  // 1 / cos(25) = 1.10
  }
}

// Why not the camera centre as the pivot: over every placement (1 mm grid)
// from which the base case's edges are in view, a 1 deg beta error turning
// about the camera centre moves the 60 mm target by theta (c + (D + h)
// cot t) >= 2.2 mm (the camera is above the markings, which are above the
// skin), against Fig. 12e's "up to 1 mm"; about the image origin it is
// 1.05 mm wherever the camera is.
TEST(Sensitivity, NoCameraPlacementGivesFig12eWithTheCameraCentreAsPivot) {
  const LensModel lens = SensitivityPinholeCamera();
  const SensitivityOptions o;
  const PlacementError centre = CalibrationErrorOverPlacements(lens, o, 1, 60, CalibrationErrorPivot::kCameraCentre);
  EXPECT_GT(centre.error_mm, 2.0) << centre.placement.height_mm << " " << centre.placement.elevation_mm;
  const PlacementError origin = CalibrationErrorOverPlacements(lens, o, 1, 60, CalibrationErrorPivot::kImageOrigin);
  EXPECT_NEAR(origin.error_mm, 60 * M_PI / 180, 0.04 * 60 * M_PI / 180);
}

// The study's camera: the closest fixed placement that keeps every edge of
// the tilt curve inside the 1288x964 imager. The 15 deg needle's edges are
// near the image plane, the 65 deg needle's ~45 mm out of it, so the camera
// sits ~80 mm above the skin; the farthest edge (65 deg) is ~94 mm away.
TEST_F(SensitivityStudy, CameraSeesEveryEdgeOfTheTiltCurveFromAsCloseAsItCan) {
  const SensitivityOptions o;
  const CameraPlacement p = StudyCameraPlacement(SensitivityPinholeCamera(), o);
  EXPECT_NEAR(p.height_mm, 79, 3);
  EXPECT_NEAR(p.elevation_mm, 4, 3);
  for (const SensitivityRow& r : *rows_) {
    if (r.scenario == "tilt") {
      EXPECT_EQ(r.edges_outside_imager, 0) << r.value;
    }
  }
  // A placement 2 mm closer along the optical axis loses an edge.
  const double a = 25 * M_PI / 180;
  SensitivityOptions closer = o;
  closer.camera = CameraPlacement{p.height_mm - 2 * std::cos(a), p.elevation_mm + 2 * std::sin(a)};
  const RigidTransform T = SensitivityCameraPose(o.geometry, *closer.camera);
  int outside = 0;
  for (double t : o.tilts_deg) {
    NeedleConfiguration c = o.base;
    c.tilt_deg = t;
    outside += EvaluateConfiguration(SensitivityPinholeCamera(), o.geometry, T, o.base, c, 0, {}, 1, 0)
                   .edges_outside_imager;
  }
  EXPECT_GT(outside, 0);
}

// Fig. 12b puts the least error at 65 deg (needle perpendicular to the
// optical axis). No faithful reading of the set-up gives that; with the
// camera fixed to the transducer where it sees the whole tilt curve, the
// least is at 25-35 deg and 65 deg is the worst. Why:
//  1. The direction of collinear points with known spacings rests on the
//     second-order perspective term at every angle (within the plane of the
//     camera centre and the needle, u(s) = f s sin(psi) / (Z + s cos(psi));
//     to first order a change of psi is a change of Z, only f s^2 / D^2
//     tells them apart), so its error is ~ sigma Z^2 / (f L^2) and hardly
//     depends on the angle: DirectionErrorHardlyDependsOnTheAngleToTheOpticalAxis.
//  2. The needle pivots about the target (depth 20 mm), so as the tilt
//     grows its markings swing out of the image plane, away from a camera
//     fixed to the transducer (middle edge 60 mm away at 15 deg, 72 mm at
//     45 deg, 91 mm at 65 deg: direction error 4.0 -> 5.3 -> 8.1 deg), and
//     the lever from the edges to the target, depth / cos(tilt) + the
//     edges' height above the skin, grows 41 -> 48 -> 67 mm.
//  3. The intersection with the image plane is ill-conditioned at small
//     tilt (1 / sin(tilt)), which makes 15 deg worse than 25-35 deg.
// Every other fixed placement that sees the tilt curve agrees
// (NoFixedPlacementPutsTheLeastErrorAtLargeTilt); only the needle turning
// about its markings puts it at 65 deg, by moving the target from 113 mm
// to 1.8 mm deep (TurningAboutTheMarkingsMovesTheTargetToTheSkin).
TEST_F(SensitivityStudy, TiltErrorIsLeastAtAModerateTilt) {
  const std::vector<double> tilt = Curve("tilt");  // 15, 25, ..., 65 deg
  ASSERT_EQ(tilt.size(), 6u);
  const size_t least = std::min_element(tilt.begin(), tilt.end()) - tilt.begin();
  EXPECT_GE(least, 1u);
  EXPECT_LE(least, 2u);
  EXPECT_EQ(std::max_element(tilt.begin(), tilt.end()) - tilt.begin(), 5);
  // Not noise: 65 deg is several times the least (14 vs 1.4 mm).
  EXPECT_GT(tilt[5], 5 * tilt[least]);
}

// Every fixed placement (4 mm grid) that keeps all edges of the tilt curve
// in the imager with the farthest edge within 130 mm (37 placements; the
// closest is 94 mm): the least error is at 35 or 45 deg for the
// intersection, the distance of the target from the line and the tip
// alike, never at 55 or 65 deg, and 65 deg is >= 5.7 times the least. 200
// trials per value: each RMS to ~5 %, against steps of >= 30 % between the
// least and 55 deg.
TEST(Sensitivity, NoFixedPlacementPutsTheLeastErrorAtLargeTilt) {
  SensitivityOptions o;
  o.trials = 200;
  o.seed = 7;
  const PlacementSurvey s = SurveyCameraPlacements(SensitivityPinholeCamera(), o, 130, 4);
  EXPECT_GT(s.placements, 20);
  for (const std::vector<int>* counts : {&s.least_intersection, &s.least_line_distance, &s.least_tip}) {
    ASSERT_EQ(counts->size(), 6u);
    EXPECT_EQ((*counts)[4] + (*counts)[5], 0);
  }
  EXPECT_GT(s.least_ratio_last_to_others, 4.0);
}

// The other reading: the needle turns about its markings (they stay in the
// camera's view, 28 mm away) and the intersection depth follows. Then the
// least error is at 55-65 deg, but because the target rises from 113 mm
// (15 deg) to 1.8 mm (65 deg) and the lever shrinks 132 -> 38 mm, not
// because the needle is perpendicular to the optical axis: the direction
// error is the same 0.85 deg at 45 and 65 deg. The paper's tilt curve keeps
// the base case's 20 mm target (its depth curve is a separate scenario),
// so this is not its geometry.
TEST(Sensitivity, TurningAboutTheMarkingsMovesTheTargetToTheSkin) {
  SensitivityOptions o;
  o.trials = 400;
  o.seed = 11;
  o.geometry.pivot = NeedlePivot::kMarkings;
  const LensModel lens = SensitivityPinholeCamera();
  const RigidTransform T = SensitivityCameraPose(o.geometry, StudyCameraPlacement(lens, o));
  const std::vector<SensitivityRow> curve = TiltCurve(lens, o, [&](const NeedleConfiguration&) { return T; });
  ASSERT_EQ(curve.size(), 6u);
  size_t least = 0;
  for (size_t i = 0; i < curve.size(); ++i) {
    if (curve[i].rms_error_mm < curve[least].rms_error_mm) least = i;
  }
  EXPECT_GE(least, 4u);
  EXPECT_GT(curve[0].target_depth_mm, 90);
  EXPECT_LT(curve[5].target_depth_mm, 5);
  EXPECT_NEAR(curve[3].target_depth_mm, 20, 1e-9);
  EXPECT_NEAR(curve[5].rms_direction_deg / curve[3].rms_direction_deg, 1.0, 0.1);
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
  const RigidTransform T = SensitivityCameraPose(o.geometry, StudyCameraPlacement(SensitivityPinholeCamera(), o));
  const SensitivityRow exact =
      EvaluateConfiguration(SensitivityPinholeCamera(), o.geometry, T, o.base, o.base, 0.0, {}, 1, 0);
  EXPECT_LT(exact.rms_error_mm, 1e-9);
}

}  // namespace
}  // namespace calbench
