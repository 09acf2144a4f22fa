#include "libcal/chain/needle_protocols.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace calbench::chain {
namespace {

using ::testing::ThrowsMessage;

// Needle poses rotated about a fixed tip: T_tracker_needle with the tip at
// tip_in_needle, the pivot at pivot. Tilts up to `tilt` rad about x and y
// of the tracker, spins freely about the shaft.
std::vector<RigidTransform> PivotPoses(const Eigen::Vector3d& tip_in_needle, const Eigen::Vector3d& pivot,
                                       int n, double tilt, double noise_mm, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, noise_mm);
  std::vector<RigidTransform> poses;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    const Eigen::Matrix3d R =
        ExpSO3({tilt * std::cos(a), tilt * std::sin(a), 0}) * ExpSO3({0, 0, 0.5 * u(rng)});
    const Eigen::Vector3d t = pivot - R * tip_in_needle + Eigen::Vector3d(g(rng), g(rng), g(rng));
    poses.emplace_back(R, t);
  }
  return poses;
}

TEST(Pivot, ExactOnNoiselessData) {
  // The pose method takes any tip offset; the paper's axis method needs
  // the tip on the axis (a needle).
  const PivotResult off_axis =
      EvaluatePivot(PivotPoses({0.3, -0.2, 152.5}, {10, -20, 300}, 50, 0.26, 0, 1));
  EXPECT_LT((off_axis.tip_in_tool - Eigen::Vector3d(0.3, -0.2, 152.5)).norm(), 1e-9);
  EXPECT_LT(off_axis.rms, 1e-9);
  const Eigen::Vector3d tip(0, 0, 152.5), pivot(10, -20, 300);
  const PivotResult r = EvaluatePivot(PivotPoses(tip, pivot, 50, 0.26, 0, 1));  // 14.8 deg, the paper's
  EXPECT_LT((r.tip_in_tool - tip).norm(), 1e-9);
  EXPECT_LT((r.pivot_in_tracker - pivot).norm(), 1e-9);
  EXPECT_LT(r.rms, 1e-9);
  EXPECT_LT(r.line_rms, 1e-9);
  EXPECT_LT((r.line_pivot - pivot).norm(), 1e-9);
  EXPECT_NEAR(r.tilt_rms_rad, 0.26, 0.01);
}

TEST(Pivot, ResidualRmsMeasuresTheTrackerNoise) {
  const Eigen::Vector3d tip(0, 0, 150), pivot(0, 0, 250);
  const double sigma = 0.2;
  const PivotResult r = EvaluatePivot(PivotPoses(tip, pivot, 200, 0.3, sigma, 2));
  // 3-D noise of sigma per axis: RMS residual sqrt(3) sigma, less the 6
  // fitted unknowns out of 600 equations (0.5 %); 200 poses: +-5 %.
  EXPECT_NEAR(r.rms, std::sqrt(3.0) * sigma, 0.1 * std::sqrt(3.0) * sigma);
  EXPECT_LT((r.pivot_in_tracker - pivot).norm(), 0.2);
  // The axes' distance to the line pivot sees 2 of the 3 noise axes.
  EXPECT_NEAR(r.line_rms, std::sqrt(2.0) * sigma, 0.1 * std::sqrt(2.0) * sigma);
}

TEST(Pivot, TooFewPosesAndNoTiltAreNamed) {
  const Eigen::Vector3d tip(0, 0, 150), pivot(0, 0, 250);
  EXPECT_THAT([&] { EvaluatePivot(PivotPoses(tip, pivot, 4, 0.3, 0, 3)); },
              ThrowsMessage<ChainInputError>(::testing::HasSubstr("too few poses for the pivot: 4")));
  // Swung in one plane (about the tracker's x only): the tip's offset
  // along that axis is free, and the axis is named.
  std::vector<RigidTransform> swing;
  for (int i = 0; i < 20; ++i) {
    const Eigen::Matrix3d R = ExpSO3({0.3 * std::sin(i), 0, 0});
    swing.emplace_back(R, pivot - R * tip);
  }
  EXPECT_THAT([&] { EvaluatePivot(swing); },
              ThrowsMessage<ChainInputError>(::testing::ContainsRegex("only about the axis \\(-?1\\.000, -?0\\.000, -?0\\.000\\)")));
  // Spun about the shaft only: no tilt, the tip's depth along it is free.
  EXPECT_THAT([&] { EvaluatePivot(PivotPoses(tip, pivot, 20, 0.0, 0, 3)); },
              ::testing::ThrowsMessage<ChainInputError>(::testing::HasSubstr("rotation diversity")));
}

TEST(StageSteps, IntersectionErrorsAgainstKnownSegmentation) {
  // 26 points: 13 lateral 2 mm steps at 10 and 20 mm depth; the needle
  // tilted 42 deg to the image plane; the segmented points offset by a
  // known error each.
  std::vector<StageStepSample> s;
  std::vector<double> known;
  const Eigen::Vector3d d = Eigen::Vector3d(0, std::cos(42 * M_PI / 180), std::sin(42 * M_PI / 180));
  for (int depth = 10; depth <= 20; depth += 10)
    for (int k = 0; k < 13; ++k) {
      StageStepSample x;
      x.index = int(s.size());
      x.stage_mm = 2.0 * k;
      const Eigen::Vector3d hit(-12 + 2.0 * k, depth, 0);
      x.needle_point = hit + 30 * d;  // some other point of the axis
      x.needle_direction = 3 * d;     // need not be unit
      const double e = 0.5 + 0.04 * x.index;
      const double a = 0.7 * x.index;
      x.segmented = hit.head<2>() + e * Eigen::Vector2d(std::cos(a), std::sin(a));
      known.push_back(e);
      s.push_back(x);
    }
  const StageStepsResult r = EvaluateStageSteps(s);
  ASSERT_EQ(r.errors.size(), 26u);
  for (size_t i = 0; i < known.size(); ++i) EXPECT_NEAR(r.errors[i], known[i], 1e-12);
  EXPECT_NEAR(r.error.mean, Mean(known), 1e-12);
  EXPECT_NEAR(r.error.std, SampleStd(known), 1e-12);
  EXPECT_EQ(r.error.count, 26);
}

TEST(StageSteps, AxisParallelToTheImagePlaneIsNamed) {
  std::vector<StageStepSample> s(3);
  for (int i = 0; i < 3; ++i) s[size_t(i)].index = i, s[size_t(i)].needle_point = {0, 10, 1};
  s[1].needle_direction = {1, 0, 0.01};
  EXPECT_THAT([&] { EvaluateStageSteps(s); },
              ::testing::ThrowsMessage<ChainInputError>(::testing::HasSubstr("sample 1: the estimated needle axis is parallel")));
}

TEST(Grid, TipErrorsAgainstHolesLocatedByThePlatePose) {
  const GridLayout layout;  // 4 x 5 at 10 mm
  const RigidTransform T_camera_plate = RigidTransform::FromRotationVector({0.4, -0.2, 0.1}, {-20, 5, 180});
  std::vector<GridSample> s;
  std::vector<double> known;
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 5; ++col) {
      GridSample g;
      g.index = int(s.size());
      g.row = row, g.col = col;
      const Eigen::Vector3d offset = 0.1 * Eigen::Vector3d(row + 1, -col, 2);
      g.tip = T_camera_plate * layout.hole(row, col) + offset;
      known.push_back(offset.norm());
      s.push_back(g);
    }
  const GridResult r = EvaluateGrid(T_camera_plate, layout, s);
  EXPECT_NEAR(r.error.rms, Summarize(known).rms, 1e-12);
  EXPECT_NEAR(r.error.max, Summarize(known).max, 1e-12);
  EXPECT_NEAR((r.holes[7] - T_camera_plate * Eigen::Vector3d(20, 10, 0)).norm(), 0, 1e-12);
  s[3].col = 5;
  EXPECT_THAT([&] { EvaluateGrid(T_camera_plate, layout, s); },
              ::testing::ThrowsMessage<ChainInputError>(::testing::HasSubstr("sample 3: hole (0, 5) is outside the 4 x 5 grid")));
}

}  // namespace
}  // namespace calbench::chain
