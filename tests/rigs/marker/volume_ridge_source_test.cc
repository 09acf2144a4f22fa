// The volume ridge source (rigs/marker/volume_ridge_source.h): a turn's
// ridges measured by the tracker's turn tracking in volumes the twin
// renders, against the truth (the MarkerTwin's true shape plus the shift
// t), with the settings of fixtures/benches/marker-volume-sim.json.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "libcal/marker/marker_shape.h"
#include "libcal/marker/pose_solve.h"
#include "rigs/marker/shaft_placement.h"
#include "rigs/marker/volume_ridge_source.h"

namespace calbench::rigs {
namespace {

constexpr double kPi = std::numbers::pi;

std::shared_ptr<const MarkerTwin> Twin() {
  return std::make_shared<const MarkerTwin>(
      ReadMarkerShapeFile(std::string(CALBENCH_FIXTURES_DIR) + "/markers/stoll2012-example2.json"));
}

// As the marker-volume-sim bench states it.
VolumeRidgeSourceConfig BenchConfig(const MarkerTwin& twin) {
  VolumeRidgeSourceConfig c = DefaultVolumeRidgeSourceConfig(
      ReadVolumeProbeFile(std::string(CALBENCH_FIXTURES_DIR) + "/transducers/x4-volume.json"), twin);
  c.probe.depth_mm = 90;
  c.probe.elevation_opening_deg = 40;
  c.probe.elevation_aperture_mm = 16;
  c.probe.elevation_near_fwhm_mm = 0.5;
  c.detection.min_height_mm = 0.11;
  return c;
}

class VolumeRidgeSourceTest : public ::testing::Test {
 protected:
  VolumeRidgeSourceTest() : twin_(Twin()), source_("ridge_volume", twin_, BenchConfig(*twin_)) {
    source_.configure();
    source_.activate();
  }
  std::shared_ptr<const MarkerTwin> twin_;
  VolumeRidgeSource source_;
};

// One turn of `frames` frames at w through Observe and FinishTurn, as the
// protocol records it (the encoder reads the true roll here).
LocationRecording RecordTurn(VolumeRidgeSource& source, const MarkerLocation& w, int frames, double t,
                             uint64_t key) {
  LocationRecording r{w, {}};
  for (int k = 0; k < frames; ++k) {
    const double theta = 0.1 + 2 * kPi * k / frames;
    const RidgeObservation o = source.Observe(w, theta, t, key + uint64_t(k));
    EXPECT_FALSE(o.l.array().isFinite().any()) << "the ridges are measured when the turn is finished";
    r.samples.push_back({theta, 0, o.l});
  }
  source.FinishTurn(r);
  return r;
}

TEST_F(VolumeRidgeSourceTest, AtAShallowLocationTheTrackedRidgesAreTheTrueShapePlusT) {
  // One turn of 24 frames 35 mm deep. Tolerance: the tracker's ridge error
  // on the twin is ~0.15 mm RMS per frame (ridge_detection.h), the echo of
  // a 0.25 mm tube comes from its side facing the probe (an imaging shift
  // up to 0.25 mm), and the turn's axis crosses y = 0 within ~0.1 mm of
  // the truth: 0.4 mm RMS. The turn's axis (the consensus of the
  // segmentations, refined on the slices) within 1 deg of the shaft the
  // robot holds. About a third of the frames lose a ridge in the speckle
  // (NaN there); no frame is a wrong combination (theta within 0.5 rad).
  const MarkerLocation w{-15, 35, kPi / 4};
  const LocationRecording r = RecordTurn(source_, w, 24, 1.5, 1000);
  ASSERT_TRUE(source_.last_turn() && source_.last_turn()->ok()) << source_.last_turn()->reason;
  EXPECT_LT(std::acos(std::min(1.0, source_.last_turn()->axis.z_axis().dot(VolumeRidgeSource::ShaftDirection(w)))),
            kPi / 180);
  const PoseSolver solver(twin_->design());
  int found = 0;
  double sum2 = 0;
  for (const RidgeSample& s : r.samples) {
    ASSERT_EQ(s.l.size(), 3);
    if (!s.l.allFinite()) continue;
    ++found;
    sum2 += (s.l - (twin_->TrueShape().Value(s.theta).array() + 1.5).matrix()).squaredNorm() / 3;
    EXPECT_LT(std::abs(AngleDifference(solver.Solve(s.l).theta, s.theta)), 0.5);
  }
  EXPECT_GE(found, 12);
  EXPECT_LE(std::sqrt(sum2 / found), 0.4);
  // Frames lost to the tracker itself, not to the detection: none is
  // tentative (the turn's roll consensus confirms the track from its first
  // frame) and a jump is a wrong combination, not a noisy roll carrying the
  // filter's prediction away (the turn's filter holds the roll relative to
  // the encoder constant): at most 2 of 24 (measured: 0).
  const TurnTrack& turn = *source_.last_turn();
  EXPECT_LE(turn.Count(TurnFrameStatus::kJump), 2);
  // The turn's axis at the marker (5 mm along the shaft from the location)
  // against the shaft the robot holds: within 0.15 mm across the shaft (the
  // mean of ~12 refined axes, each 0.1-0.2 mm off; measured 0.05-0.12 mm
  // on the volume bench's locations, the largest at 60 deg pitch), and its
  // crossing of y = 0 within 0.15 mm along it (measured 0.02-0.05 at
  // 30-45 deg).
  const Eigen::Vector3d u = VolumeRidgeSource::ShaftDirection(w), marker = Eigen::Vector3d(w.x, 0, w.z) + 5 * u;
  const Eigen::Vector3d o = turn.axis.origin(), z = turn.axis.z_axis();
  const Eigen::Vector3d across = o + z.dot(marker - o) * z - marker;
  const Eigen::Vector3d crossing = o - o.y() / z.y() * z;
  RecordProperty("axis_error_mm", std::to_string(across.norm()));
  RecordProperty("crossing_error_mm", std::to_string(u.dot(crossing - Eigen::Vector3d(w.x, 0, w.z))));
  RecordProperty("frames_all_ridges", found);
  EXPECT_LT(across.norm(), 0.15);
  EXPECT_LT(std::abs(u.dot(crossing - Eigen::Vector3d(w.x, 0, w.z))), 0.15);
}

TEST_F(VolumeRidgeSourceTest, ATurnIsKeyedAndAMarkerOutOfTheVolumeIsNotFound) {
  const MarkerLocation w{-15, 35, kPi / 4};
  const LocationRecording a = RecordTurn(source_, w, 12, 1.5, 77), b = RecordTurn(source_, w, 12, 1.5, 77);
  for (std::size_t k = 0; k < a.samples.size(); ++k) {
    for (int i = 0; i < 3; ++i) {
      EXPECT_TRUE(a.samples[k].l(i) == b.samples[k].l(i) ||
                  (std::isnan(a.samples[k].l(i)) && std::isnan(b.samples[k].l(i))));
    }
  }
  // Pushed 40 mm along the shaft: the marker leaves the 30 mm box.
  const LocationRecording out = RecordTurn(source_, w, 12, 40, 200);
  for (const RidgeSample& s : out.samples) EXPECT_FALSE(s.l.array().isFinite().any());
}

TEST_F(VolumeRidgeSourceTest, FinishingATurnOfOtherFramesIsRefusedNamingTheSource) {
  const MarkerLocation w{-15, 35, kPi / 4};
  source_.Observe(w, 0.1, 1.5, 1);
  LocationRecording r{w, {{0.1, 0, {}}, {0.2, 0, {}}}};
  try {
    source_.FinishTurn(r);
    FAIL() << "a turn of 2 frames was finished after 1 observed";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("ridge_volume"), std::string::npos) << e.what();
  }
}

TEST(VolumeRidgeSource, ABadBoxIsRefusedNamingTheSource) {
  const auto twin = Twin();
  VolumeRidgeSourceConfig c = BenchConfig(*twin);
  c.roi_voxels = {4, 48, 96};
  try {
    VolumeRidgeSource bad("ridge_volume", twin, c);
    FAIL() << "a 4-voxel box was accepted";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("ridge_volume"), std::string::npos);
  }
}

TEST(VolumeRidgeSource, ObservingBeforeActivationIsRefused) {
  const auto twin = Twin();
  VolumeRidgeSource source("ridge_volume", twin, BenchConfig(*twin));
  EXPECT_THROW(source.Observe({0, 50, kPi / 4}, 0, 0, 1), DeviceError);
}

}  // namespace
}  // namespace calbench::rigs
