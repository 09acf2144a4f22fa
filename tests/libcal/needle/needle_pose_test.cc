// The closed-form needle pose against synthetic ground truth: exact on
// noiseless points through the paper's distorting lens, improved by the
// refinement under the paper's 2.5 px noise, and every degenerate input
// refused by name.
#include "libcal/needle/needle_pose.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace calbench {
namespace {

struct TrueNeedle {
  Eigen::Vector3d P1;  // first edge, camera frame, mm
  Eigen::Vector3d U;   // unit direction first -> last edge
};

std::vector<Eigen::Vector3d> EdgePoints(const TrueNeedle& n, const NeedleMarkings& m) {
  std::vector<Eigen::Vector3d> out;
  for (double c : m.EdgeOffsets()) out.push_back(n.P1 + c * n.U);
  return out;
}

std::vector<Eigen::Vector2d> ProjectAll(const LensModel& lens, const std::vector<Eigen::Vector3d>& points) {
  std::vector<Eigen::Vector2d> out;
  for (const Eigen::Vector3d& p : points) out.push_back(lens.Project(p));
  return out;
}

// A needle in front of the camera, 80-120 mm away, at 40-90 deg to the
// optical axis (the paper's range), spanning at most the image's middle.
TrueNeedle RandomNeedle(std::mt19937& rng, double length_mm) {
  std::uniform_real_distribution<double> u(-1, 1);
  const double depth = 100 + 20 * u(rng);
  const double tilt = (65 + 25 * u(rng)) * M_PI / 180;  // angle to the optical axis
  const double roll = M_PI * u(rng);
  const Eigen::Vector3d U(std::sin(tilt) * std::cos(roll), std::sin(tilt) * std::sin(roll), std::cos(tilt));
  const Eigen::Vector3d centre(10 * u(rng), 10 * u(rng), depth);
  return {centre - 0.5 * length_mm * U, U};
}

NeedleMarkings UnequalMarkings(int p) {
  const double pattern[] = {5.0, 12.5, 7.0, 10.0, 3.5, 9.0};
  NeedleMarkings m;
  for (int i = 0; i + 1 < p; ++i) m.spacings_mm.push_back(pattern[i]);
  m.tip_to_first_edge_mm = 42.0;
  return m;
}

double Length(const NeedleMarkings& m) { return m.EdgeOffsets().back(); }

void ExpectExact(const NeedlePose& pose, const TrueNeedle& truth, const NeedleMarkings& m, double tol_mm) {
  const std::vector<Eigen::Vector3d> expected = EdgePoints(truth, m);
  ASSERT_EQ(pose.points_camera.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_LT((pose.points_camera[i] - expected[i]).norm(), tol_mm) << "P_" << i + 1;
  }
  EXPECT_LT((pose.direction_camera - truth.U).norm(), tol_mm / Length(m));
  EXPECT_LT((pose.tip_camera - (truth.P1 - m.tip_to_first_edge_mm * truth.U)).norm(),
            tol_mm * (1 + m.tip_to_first_edge_mm / Length(m)));
}

// Noiseless rays: the closed form is exact to rounding (1e-9 mm at
// ~100 mm, i.e. 1e-11 relative), equal and unequal spacings, 3-7 points.
TEST(NeedlePose, ClosedFormIsExactOnNoiselessRays) {
  std::mt19937 rng(14);
  for (int p = 3; p <= 7; ++p) {
    for (const NeedleMarkings& m : {NeedleMarkings::Equal(p, 10.0, 30.0), UnequalMarkings(p)}) {
      for (int trial = 0; trial < 20; ++trial) {
        const TrueNeedle truth = RandomNeedle(rng, Length(m));
        const std::vector<Eigen::Vector3d> points = EdgePoints(truth, m);
        const NeedlePose pose = SolveNeedlePoseFromRays(points, m);
        ExpectExact(pose, truth, m, 1e-9);
      }
    }
  }
}

// Through the paper's lens (OPENCV5, k1 = -0.231): pixels projected by mrcal
// and unprojected again (eq. 2 through the lens model). mrcal's iterative
// unprojection stops at ~1e-11 rad, so the bound is 1e-9 relative to the
// needle's distance (1e-7 mm at 100 mm), not 1e-9 mm as for exact rays.
TEST(NeedlePose, ClosedFormIsExactThroughTheDistortingLens) {
  const LensModel lens = NeedlePaperCamera();
  std::mt19937 rng(15);
  for (int p = 3; p <= 7; ++p) {
    for (const NeedleMarkings& m : {NeedleMarkings::Equal(p, 10.0, 30.0), UnequalMarkings(p)}) {
      for (int trial = 0; trial < 10; ++trial) {
        const TrueNeedle truth = RandomNeedle(rng, Length(m));
        const std::vector<Eigen::Vector2d> q = ProjectAll(lens, EdgePoints(truth, m));
        const NeedlePose pose = SolveNeedlePose(lens, q, m);
        ExpectExact(pose, truth, m, 1e-9 * truth.P1.norm());
        EXPECT_LT(pose.reprojection_rms_px, 1e-6);
      }
    }
  }
}

// Under sigma = 2.5 px edge noise the reprojection refinement (the maximum-
// likelihood estimate, spacings enforced) beats the closed form. With 3
// points the closed form already fits the in-plane data exactly (the two
// differ by < 1 %); the gain grows with the points' redundancy, so the test
// uses 7: direction mean-square error ~20 % smaller, tip ~10 %. 300 seeded
// trials give the ratios to ~3 %, against margins of 10 % and 3 %.
TEST(NeedlePose, RefinementReducesErrorUnderNoise) {
  const LensModel lens = NeedlePaperCamera();
  const NeedleMarkings m = NeedleMarkings::Equal(7, 10.0, 30.0);
  const TrueNeedle truth{{-15, 5, 60}, Eigen::Vector3d(0.9, 0.2, 0.35).normalized()};
  const Eigen::Vector3d tip = truth.P1 - m.tip_to_first_edge_mm * truth.U;
  const std::vector<Eigen::Vector2d> clean = ProjectAll(lens, EdgePoints(truth, m));
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 2.5);
  double closed_dir = 0, refined_dir = 0, closed_tip = 0, refined_tip = 0;
  for (int t = 0; t < 300; ++t) {
    std::vector<Eigen::Vector2d> q = clean;
    for (Eigen::Vector2d& x : q) x += Eigen::Vector2d(noise(rng), noise(rng));
    const NeedlePose closed = SolveNeedlePose(lens, q, m);
    const NeedlePose refined = RefineNeedlePose(lens, q, m, closed);
    ASSERT_TRUE(refined.refined);
    ASSERT_TRUE(refined.covariance.has_value());
    EXPECT_LE(refined.reprojection_rms_px, closed.reprojection_rms_px + 1e-9);
    closed_dir += (closed.direction_camera - truth.U).squaredNorm();
    refined_dir += (refined.direction_camera - truth.U).squaredNorm();
    closed_tip += (closed.tip_camera - tip).squaredNorm();
    refined_tip += (refined.tip_camera - tip).squaredNorm();
  }
  EXPECT_LT(refined_dir, 0.9 * closed_dir);
  EXPECT_LT(refined_tip, 0.97 * closed_tip);
}

TEST(NeedlePose, RefinementCovarianceMatchesItsScatter) {
  const LensModel lens = NeedlePaperCamera();
  const NeedleMarkings m = NeedleMarkings::Equal(4, 10.0, 0.0);
  const TrueNeedle truth{{-12, 8, 80}, Eigen::Vector3d(0.95, -0.1, 0.3).normalized()};
  const std::vector<Eigen::Vector2d> clean = ProjectAll(lens, EdgePoints(truth, m));
  std::mt19937 rng(8);
  std::normal_distribution<double> noise(0, 2.5);
  double scatter = 0, predicted = 0;
  const int trials = 300;
  for (int t = 0; t < trials; ++t) {
    std::vector<Eigen::Vector2d> q = clean;
    for (Eigen::Vector2d& x : q) x += Eigen::Vector2d(noise(rng), noise(rng));
    const NeedlePose refined = RefineNeedlePose(lens, q, m, SolveNeedlePose(lens, q, m));
    scatter += (refined.points_camera.front() - truth.P1).squaredNorm();
    predicted += refined.covariance->topLeftCorner<3, 3>().trace();
  }
  // Linearised covariance vs the Monte-Carlo mean square error of P_1: equal
  // within the 300-sample spread (~8 % on a variance of a few dof) plus the
  // non-linearity of depth; 0.7 .. 1.4 is a loose but failing-able band.
  const double ratio = scatter / predicted;
  EXPECT_GT(ratio, 0.7);
  EXPECT_LT(ratio, 1.4);
}

NeedlePoseFailure FailureOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const NeedlePoseError& e) {
    EXPECT_NE(std::string(e.what()).find(ToString(e.failure())), std::string::npos) << e.what();
    return e.failure();
  }
  ADD_FAILURE() << "no NeedlePoseError";
  return NeedlePoseFailure::kTooFewPoints;
}

TEST(NeedlePose, DegenerateInputsAreRefusedByName) {
  const LensModel lens = NeedlePaperCamera();
  const NeedleMarkings m3 = NeedleMarkings::Equal(3, 10.0, 30.0);
  const TrueNeedle truth{{-10, 0, 90}, Eigen::Vector3d(1, 0.1, 0.2).normalized()};
  const std::vector<Eigen::Vector2d> q = ProjectAll(lens, EdgePoints(truth, m3));

  const std::vector<Eigen::Vector2d> two(q.begin(), q.begin() + 2);
  EXPECT_EQ(FailureOf([&] { SolveNeedlePose(lens, two, NeedleMarkings::Equal(2, 10, 0)); }),
            NeedlePoseFailure::kTooFewPoints);
  EXPECT_EQ(FailureOf([&] { SolveNeedlePose(lens, q, NeedleMarkings::Equal(4, 10, 0)); }),
            NeedlePoseFailure::kSpacingMismatch);
  NeedleMarkings negative = m3;
  negative.spacings_mm[1] = -10;
  EXPECT_EQ(FailureOf([&] { SolveNeedlePose(lens, q, negative); }), NeedlePoseFailure::kSpacingMismatch);

  // 20 px off the line of the other two: not a needle.
  std::vector<Eigen::Vector2d> bent = q;
  const Eigen::Vector2d along = (q[2] - q[0]).normalized();
  bent[1] += 20 * Eigen::Vector2d(-along.y(), along.x());
  EXPECT_EQ(FailureOf([&] { SolveNeedlePose(lens, bent, m3); }), NeedlePoseFailure::kNotCollinear);

  // The needle pointing at the camera centre: all edges on one pixel.
  const TrueNeedle at_camera{{5, 3, 80}, Eigen::Vector3d(5, 3, 80).normalized()};
  EXPECT_EQ(FailureOf([&] { SolveNeedlePose(lens, ProjectAll(lens, EdgePoints(at_camera, m3)), m3); }),
            NeedlePoseFailure::kAlongRay);

  // Image points out of the needle's order (the second beyond the third):
  // no line in front of the camera has them with positive spacings.
  std::vector<Eigen::Vector2d> line;
  for (int i = 0; i < 3; ++i) line.push_back({500.0 + 100 * i, 500.0});
  EXPECT_NO_THROW(SolveNeedlePose(lens, line, m3));
  std::swap(line[1], line[2]);
  const NeedlePoseFailure f = FailureOf([&] { SolveNeedlePose(lens, line, m3); });
  EXPECT_TRUE(f == NeedlePoseFailure::kBehindCamera || f == NeedlePoseFailure::kDegenerateSystem) << ToString(f);
}

TEST(NeedlePose, LineMeetsThePlaneZEqualsZero) {
  const NeedleLine line{{1, 2, 10}, Eigen::Vector3d(1, 0, -1).normalized()};
  const std::optional<Eigen::Vector3d> x = line.IntersectZPlane();
  ASSERT_TRUE(x.has_value());
  EXPECT_NEAR((*x - Eigen::Vector3d(11, 2, 0)).norm(), 0, 1e-12);
  EXPECT_FALSE((NeedleLine{{0, 0, 1}, Eigen::Vector3d::UnitX()}.IntersectZPlane().has_value()));
  const RigidTransform T = RigidTransform::FromRotationVector({0.1, -0.2, 0.3}, {4, 5, 6});
  const NeedleLine moved = line.Transformed(T);
  EXPECT_NEAR((moved.point - T * line.point).norm(), 0, 1e-12);
  EXPECT_NEAR((moved.direction - T.rotation() * line.direction).norm(), 0, 1e-12);
}

}  // namespace
}  // namespace calbench

namespace calbench {
namespace {

// A marking edge is a circle of radius r around the axis. The point of it
// nearest the camera (on the generator facing the camera) projects onto the
// axis' image line, so that is the point an extraction finds on the
// centreline; solved from those points, the pose is the generator's, and
// NeedleAxisFromNearGenerator gives back the axis exactly.
TEST(NeedlePose, TheAxisIsRecoveredFromEdgesSeenOnTheNeedlesSurface) {
  std::mt19937 rng(7);
  const double radius = 0.65;  // a 1.3 mm needle
  for (int trial = 0; trial < 20; ++trial) {
    const NeedleMarkings m = NeedleMarkings::Equal(5, 10.0, 30.0);
    const TrueNeedle truth = RandomNeedle(rng, Length(m));
    std::vector<Eigen::Vector3d> seen;
    for (const Eigen::Vector3d& P : EdgePoints(truth, m)) {
      // Nearest circle point to the camera centre O = 0: O projected onto
      // the circle's plane, pushed out to the radius.
      const Eigen::Vector3d in_plane = -P - (-P).dot(truth.U) * truth.U;
      seen.push_back(P + radius * in_plane.normalized());
      // It lies in the plane through the camera centre and the axis, so on
      // the axis' image line.
      EXPECT_LT(std::abs(seen.back().normalized().dot(truth.P1.cross(truth.U).normalized())), 1e-12);
    }
    const NeedlePose surface = SolveNeedlePoseFromRays(seen, m);
    EXPECT_NEAR((surface.points_camera.front() - truth.P1).norm(), radius, 1e-9);  // off by the radius
    ExpectExact(NeedleAxisFromNearGenerator(surface, radius), truth, m, 1e-9);
  }
}

}  // namespace
}  // namespace calbench
