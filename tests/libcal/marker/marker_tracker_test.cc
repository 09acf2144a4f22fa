// The marker tracker per volume on small synthetic volumes
// (synthetic_shaft_volume.h: exact truth, cheap): the pose against the
// truth, the filter's jump and loss flags, the named per-volume results of
// bad volumes with the run going on, the calibrated (method 1) solve, and
// the calibration recording from tracked volumes. The realistic test on the
// volume twin is tests/apps/track-marker.
#include "libcal/marker/marker_tracker.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "tests/libcal/marker/marker_fixtures.h"
#include "tests/libcal/marker/synthetic_shaft_volume.h"

namespace calbench {
namespace {

using testing::MakeShaftVolume;
using testing::SyntheticShaft;

constexpr double kDt = 0.05;  // 20 volumes/s

// A marker on the synthetic shaft at roll theta and shift t (mm along the
// axis from shaft.point): ridge i at f_i(theta) + t.
struct SyntheticMarker {
  SyntheticShaft shaft;
  double theta = 1.0;
  double t = -4;
  Eigen::Vector3d Origin() const { return shaft.point + t * shaft.direction.normalized(); }
};

Volume Render(const MarkerShape& shape, SyntheticMarker m, unsigned seed) {
  const Eigen::VectorXd f = shape.Value(m.theta);
  m.shaft.ridge_s.clear();
  for (int i = 0; i < f.size(); ++i) m.shaft.ridge_s.push_back(f(i) + m.t);
  m.shaft.seed = seed;
  return MakeShaftVolume(m.shaft);
}

// Volume k of a sequence: the shaft moving laterally at 5 mm/s, the marker
// turning at 1 rad/s.
SyntheticMarker Moving(int k) {
  SyntheticMarker m;
  m.shaft.point.x() += 5 * k * kDt;
  m.theta = 1.0 + 1.0 * k * kDt;
  return m;
}

MarkerTrackerOptions Options() {
  MarkerTrackerOptions o;
  o.detection.surface_radius_mm = SyntheticShaft{}.radius;
  return o;
}

VolumeGeometry Geometry() { return {{100, 56, 120}, {0.301, 0.386, 0.314}, Eigen::Vector3d::Zero()}; }

// The synthetic shaft's surface echo is blurred by sigma 0.35 mm on a
// 0.3-0.39 mm grid: a ridge is located to ~0.1 mm (its centroid over ~3
// voxels of noisy echo), so theta scatters by eps_theta x 0.1 = 0.074 rad
// for the paper's marker (eq. 20, eps_theta = 0.74) and t by
// eps_t x 0.1 = 0.06 mm; the axis through the echoing half of the shaft
// is refined on the slice to a fraction of the radius (0.2 mm) and ~2 deg
// (shaft_segmentation_test). Per volume: position within 0.5 mm, theta
// within 0.2 rad (2.7 sigma), the axis within 3 deg; the filtered pose
// is not worse than 0.5 mm either.
TEST(MarkerTracker, SyntheticSequenceAgainstTheTruth) {
  const MarkerShape shape = testing::LoadMarker("stoll2012-example2");
  MarkerTracker tracker(shape, Geometry(), Options());
  for (int k = 0; k < 6; ++k) {
    SCOPED_TRACE(k);
    const SyntheticMarker m = Moving(k);
    const TrackedVolume r = tracker.Track(Render(shape, m, 10 + k), k * kDt, "synthetic-" + std::to_string(k));
    ASSERT_EQ(r.status, TrackStatus::kOk) << r.detail;
    EXPECT_EQ(r.filter, k == 0 ? FilterStatus::kInitialised : FilterStatus::kAccepted);
    EXPECT_EQ(r.tentative, k < 2);  // confirmed by two accepted measurements after the start
    ASSERT_TRUE(r.T_im_M && r.measured && r.pose);
    EXPECT_LT((r.measured->T_im_M.translation() - m.Origin()).norm(), 0.5);
    EXPECT_LT(std::abs(AngleDifference(r.measured->solve.theta, m.theta)), 0.2);
    const Eigen::Vector3d z = m.shaft.direction.normalized();
    EXPECT_LT(std::acos(std::min(1.0, r.measured->T_im_M.rotation().col(2).dot(z))), 3 * std::numbers::pi / 180);
    EXPECT_LT((r.T_im_M->translation() - m.Origin()).norm(), 0.5);
    EXPECT_LT(std::abs(AngleDifference(r.theta, m.theta)), 0.2);
    // T_im_M is frame A's composition with T_A_M(theta, t) (eq. 1).
    const RigidTransform T = r.measured->T_im_A * MarkerTransformInA(r.measured->solve.theta, r.measured->solve.t);
    EXPECT_LT(CompareTransforms(T, r.measured->T_im_M).translation_mm, 1e-9);
    // The location the calibration would use: where the axis crosses y = 0.
    EXPECT_NEAR(r.measured->where.phi, std::atan2(z.z(), z.y()), 0.06);
  }
}

// A jump of 5 mm along the shaft between two volumes (the filter's
// innovation sigma along it is ~0.6 mm, the gate 5.75 sigma) re-initialises
// the filter and is flagged, with the new pose right; the next volume is
// fused again.
TEST(MarkerTracker, InjectedJumpIsFlagged) {
  const MarkerShape shape = testing::LoadMarker("stoll2012-example2");
  MarkerTracker tracker(shape, Geometry(), Options());
  for (int k = 0; k < 5; ++k) {
    SCOPED_TRACE(k);
    SyntheticMarker m = Moving(k);
    if (k >= 3) m.t += 5;
    const TrackedVolume r = tracker.Track(Render(shape, m, 20 + k), k * kDt, "v" + std::to_string(k));
    ASSERT_TRUE(r.T_im_M) << r.detail;
    EXPECT_EQ(r.status, k == 3 ? TrackStatus::kJump : TrackStatus::kOk) << r.detail;
    EXPECT_EQ(r.filter, k == 0 ? FilterStatus::kInitialised
                               : k == 3 ? FilterStatus::kReinitialised : FilterStatus::kAccepted);
    EXPECT_EQ(r.tentative, k < 2 || k >= 3);  // a jump starts a new, unconfirmed track
    if (k == 3) {
      EXPECT_GT(r.mahalanobis2, PoseFilterOptions{}.innovation_gate);
      EXPECT_NE(r.detail.find("v3: the measurement is"), std::string::npos) << r.detail;
    }
    EXPECT_LT((r.T_im_M->translation() - m.Origin()).norm(), 0.5);
  }
}

// Bad volumes are named per-volume results and the run goes on: a volume of
// another size or spacing, one without a shaft (noise only), the marker
// moved out of the volume (the shaft still in it). None of them has a
// pose; the filter coasts and, after lost_after of them, reports the loss;
// the next good volume starts a new track.
TEST(MarkerTracker, BadVolumesAreNamedAndTheRunGoesOn) {
  const MarkerShape shape = testing::LoadMarker("stoll2012-example2");
  MarkerTrackerOptions options = Options();
  options.filter.lost_after = 4;
  MarkerTracker tracker(shape, Geometry(), options);
  int k = 0;
  auto track = [&](const Volume& v, const std::string& name) { return tracker.Track(v, (k++) * kDt, name); };
  ASSERT_EQ(track(Render(shape, Moving(0), 30), "good-0").status, TrackStatus::kOk);

  SyntheticMarker small = Moving(1);
  TrackedVolume r = track(MakeShaftVolume(small.shaft, {80, 56, 120}), "small.mha");
  EXPECT_EQ(r.status, TrackStatus::kWrongSize);
  EXPECT_EQ(r.filter, FilterStatus::kCoasted);
  EXPECT_FALSE(r.T_im_M);
  EXPECT_NE(r.detail.find("small.mha: the volume has 80 x 56 x 120 voxels, the sequence 100 x 56 x 120"),
            std::string::npos)
      << r.detail;

  Volume spaced = Render(shape, Moving(2), 31);
  spaced.spacing.z() = 0.4;
  r = track(spaced, "spaced.mha");
  EXPECT_EQ(r.status, TrackStatus::kWrongSpacing);
  EXPECT_NE(r.detail.find("spaced.mha: the voxel spacing"), std::string::npos) << r.detail;
  EXPECT_FALSE(r.T_im_M);

  SyntheticMarker none = Moving(3);
  none.shaft.point = {0, 0, 500};  // nothing but noise in view
  r = track(MakeShaftVolume(none.shaft), "empty.mha");
  EXPECT_EQ(r.status, TrackStatus::kNoShaft);
  EXPECT_NE(r.detail.find("empty.mha: no shaft"), std::string::npos) << r.detail;
  EXPECT_FALSE(r.T_im_M);

  // The marker slides out along the shaft (beyond the tip's end of the
  // volume): the shaft is seen, the ridges are not.
  SyntheticMarker outside = Moving(4);
  outside.t = 60;
  outside.shaft.tip_s = 80;
  r = track(Render(shape, outside, 32), "outside.mha");
  EXPECT_TRUE(r.status == TrackStatus::kMarkerOutside || r.status == TrackStatus::kTooFewRidges) << ToString(r.status);
  EXPECT_FALSE(r.T_im_M);
  EXPECT_TRUE(r.lost()) << ToString(r.filter);  // the fourth volume in a row without a measurement
  EXPECT_NE(r.detail.find("track lost"), std::string::npos) << r.detail;

  r = track(Render(shape, Moving(5), 33), "good-5");
  EXPECT_EQ(r.status, TrackStatus::kOk) << r.detail;
  EXPECT_EQ(r.filter, FilterStatus::kInitialised);
  EXPECT_LT((r.T_im_M->translation() - Moving(5).Origin()).norm(), 0.5);

  r = tracker.Skip((k++) * kDt, "broken.mha", TrackStatus::kUnreadable, "truncated data");
  EXPECT_EQ(r.status, TrackStatus::kUnreadable);
  EXPECT_EQ(r.detail, "broken.mha: truncated data");
  EXPECT_EQ(r.filter, FilterStatus::kCoasted);
}

// Method 1's corrected solve (fixed point with the nominal solver, then
// Newton on the corrected shape) against the exact minimiser with the
// corrected shape (a solver built for it, 0.1 s each): the same theta and t
// to 1e-7 (both refine to the same stationary point), while the correction
// itself moves theta by ~0.1 rad: this is method 1, not the nominal solve.
TEST(MarkerTracker, CorrectedSolveIsMethodOne) {
  const MarkerShape nominal = testing::LoadMarker("stoll2012-example2");
  std::vector<LocationCorrection> corrections;
  const MarkerLocation where[5] = {{-10, 25, 0.5}, {10, 25, 0.5}, {0, 35, 0.8}, {0, 30, 1.0}, {-5, 40, 0.6}};
  for (int m = 0; m < 5; ++m) {
    LocationCorrection c;
    c.where = where[m];
    for (int i = 0; i < 3; ++i)
      c.ridges.push_back(RidgeCurve{{0.05 * (i - 1)}, {0.2 * std::cos(i + m * 0.3)}, {0.1 * std::sin(2.0 * i - m)}});
    c.theta_error = RidgeCurve{{0}, {}, {}};
    c.t_error = RidgeCurve{{0}, {}, {}};
    corrections.push_back(c);
  }
  const ShapeCalibration calibration(nominal, corrections, 40);
  const MarkerTracker tracker(calibration, Geometry(), Options());
  const MarkerLocation at{2, 31, 0.7};
  const PoseSolver exact(calibration.CorrectedShape(at));
  const PoseSolver plain(nominal);
  std::mt19937 rng(4);
  std::normal_distribution<double> noise(0, 0.1);
  double moved = 0;
  for (double theta = 0.3; theta < 6.2; theta += 0.7) {
    Eigen::VectorXd l = exact.shape().Value(theta).array() + 12.0;
    for (int i = 0; i < l.size(); ++i) l(i) += noise(rng);
    const PoseSolution fixed = tracker.Solve(l, at), truth = exact.Solve(l);
    EXPECT_LT(std::abs(AngleDifference(fixed.theta, truth.theta)), 1e-7) << theta;
    EXPECT_LT(std::abs(fixed.t - truth.t), 1e-7) << theta;
    EXPECT_NEAR(fixed.residual, truth.residual, 1e-7) << theta;
    moved = std::max(moved, std::abs(AngleDifference(plain.Solve(l).theta, truth.theta)));
  }
  EXPECT_GT(moved, 0.05);
}

TEST(MarkerTracker, ShaftLocationIsTheCalibrationsLocation) {
  // rigs/marker/shaft_placement.h: the shaft through (x, 0, z) along (0, cos phi, sin phi).
  const double phi = 0.8;
  const Eigen::Vector3d d(0, std::cos(phi), std::sin(phi));
  const MarkerLocation w = ShaftLocation(Eigen::Vector3d(3, 0, 30) + 7 * d, d);
  EXPECT_NEAR(w.x, 3, 1e-12);
  EXPECT_NEAR(w.z, 30, 1e-12);
  EXPECT_NEAR(w.phi, phi, 1e-12);
}

TEST(MarkerTracker, RecordingFromTrackedVolumes) {
  TrackedVolume measured, missing;
  measured.measured.emplace();
  measured.measured->l = Eigen::Vector3d(1, 2, 3);
  const LocationRecording rec =
      RecordingFromTrack({1, 30, 0.5}, {measured, missing}, {0.1, 0.2}, {0, 0.5}, 3);
  ASSERT_EQ(rec.samples.size(), 2u);
  EXPECT_EQ(rec.samples[0].l, Eigen::VectorXd(Eigen::Vector3d(1, 2, 3)));
  EXPECT_DOUBLE_EQ(rec.samples[1].theta, 0.2);
  EXPECT_DOUBLE_EQ(rec.samples[1].t, 0.5);
  EXPECT_EQ(rec.samples[1].l.size(), 3);
  EXPECT_TRUE(rec.samples[1].l.array().isNaN().all());
  EXPECT_THROW(RecordingFromTrack({}, {measured}, {0.1, 0.2}, {0}, 3), std::invalid_argument);
}

}  // namespace
}  // namespace calbench
