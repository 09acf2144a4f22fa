#include "libcal/marker/ridge_detection.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "tests/libcal/marker/marker_fixtures.h"
#include "tests/libcal/marker/synthetic_shaft_volume.h"

namespace calbench {
namespace {

using testing::MakeShaftVolume;
using testing::SyntheticShaft;

TEST(RidgeDetection, SyntheticMarker) {
  const PoseSolver solver(testing::LoadMarker("stoll2012-example2"));
  SyntheticShaft shaft;
  const double theta = 1.0;
  const std::optional<RigidTransform> T_im_A = ShaftFrameA(MakeShaftVolume(shaft, {4, 4, 4}), shaft.apex, shaft.point, shaft.direction);
  (void)T_im_A;
  // Frame A of the true axis in the real volume.
  Volume probe = MakeShaftVolume(SyntheticShaft{.ridge_s = {}, .noise = 0}, {100, 56, 120});
  const std::optional<RigidTransform> A = ShaftFrameA(probe, shaft.apex, shaft.point, shaft.direction);
  ASSERT_TRUE(A);
  const Eigen::Vector3d z = shaft.direction.normalized();
  const double origin_s = (A->translation() - shaft.point).dot(z);
  const Eigen::VectorXd f = solver.shape().Value(theta);
  const double t = 12 - f.minCoeff();  // marker 12-22 mm from the origin
  for (int i = 0; i < f.size(); ++i) shaft.ridge_s.push_back(f[i] + t + origin_s);
  const Volume volume = MakeShaftVolume(shaft);
  ShaftSegmentationOptions seg_options;
  const ShaftSegmentation seg = SegmentShaft(volume, seg_options);
  ASSERT_TRUE(seg.ok()) << seg.reason;
  RidgeDetectionOptions options;
  options.surface_radius_mm = shaft.radius;
  const RidgeDetection det = DetectRidges(volume, seg.frame, solver, options);
  ASSERT_TRUE(det.ok()) << det.reason;
  std::printf("shift %.3f candidates %zu combos %d\n", det.axis_shift_mm, det.candidates.size(), det.combinations);
  for (const auto& c : det.candidates) std::printf("  cand l %.3f corr %.3f h %.3f\n", c.l, c.correlation, c.height);
  const double origin_err = (det.frame.origin() - A->translation()).norm();
  std::printf("truth l: %.3f %.3f %.3f  t %.3f theta %.3f; origin err %.3f\n", f[0] + t, f[1] + t, f[2] + t, t, theta, origin_err);
  std::printf("meas  l: %.3f %.3f %.3f  t %.3f theta %.3f res %.3f\n", det.l[0], det.l[1], det.l[2], det.pose.t, det.pose.theta, det.pose.residual);
}

}  // namespace
}  // namespace calbench
