// The volume ridge source (rigs/marker/volume_ridge_source.h): ridges
// measured by the tracker in volumes the twin renders, against the truth
// (the MarkerTwin's true shape plus the shift t), with the settings of
// fixtures/benches/marker-volume-sim.json.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "libcal/marker/marker_shape.h"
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

TEST_F(VolumeRidgeSourceTest, AtShallowLocationsTheDetectedRidgesAreTheTrueShapePlusT) {
  // 12 rolls at two of the paper's locations 35 mm deep. Tolerance: the
  // tracker's ridge error on the twin is ~0.2 mm RMS (ridge_detection.h)
  // and the echo of a 0.25 mm tube comes from its side facing the probe
  // (an imaging shift up to 0.25 mm): 0.4 mm RMS. About half the rolls
  // lose a ridge in the speckle (README: a third on the full grid at
  // 30 mm), each a NaN frame, never a wrong one here.
  for (const MarkerLocation& w : {MarkerLocation{-15, 35, kPi / 4}, MarkerLocation{15, 35, kPi / 6}}) {
    int found = 0;
    double sum2 = 0;
    for (int k = 0; k < 12; ++k) {
      const double theta = 2 * kPi * k / 12 + 0.1, t = 1.5;
      const RidgeObservation o = source_.Observe(w, theta, t, uint64_t(1000 + k));
      ASSERT_EQ(o.l.size(), 3);
      if (!o.l.allFinite()) {
        EXPECT_FALSE(std::isfinite(o.l(0)) || std::isfinite(o.l(1)) || std::isfinite(o.l(2)));
        continue;
      }
      ++found;
      sum2 += (o.l - (twin_->TrueShape().Value(theta).array() + t).matrix()).squaredNorm() / 3;
    }
    EXPECT_GE(found, 5) << "x " << w.x << " phi " << w.phi;
    EXPECT_LE(std::sqrt(sum2 / found), 0.4) << "x " << w.x << " phi " << w.phi;
  }
}

TEST_F(VolumeRidgeSourceTest, AFrameIsKeyedAndAMarkerOutOfTheVolumeIsNotFound) {
  const MarkerLocation w{-15, 35, kPi / 4};
  const RidgeObservation a = source_.Observe(w, 0.7, 1.5, 77), b = source_.Observe(w, 0.7, 1.5, 77);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(a.l(i) == b.l(i) || (std::isnan(a.l(i)) && std::isnan(b.l(i))));
  // Pushed 40 mm along the shaft: the marker leaves the 30 mm box.
  const RidgeObservation out = source_.Observe(w, 0.7, 40, 78);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(std::isnan(out.l(i)));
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
