// The recorded-volumes format (volume_recording.h): a manifest round-trips
// every field; each bad field is refused naming the file and the JSON
// Pointer; a frame off the manifest's grid is named with what differs; a
// folder without locations is named. Tracking is tested on recorded runs
// (tests/rigs/protocol/marker_protocol_test.cc, tests/apps/cal-marker).
#include "libcal/marker/volume_recording.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>
#include <numbers>

#include "libcal/io/document_error.h"
#include "tests/libcal/io/test_util.h"

namespace calbench {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

VolumeLocationManifest Sample() {
  VolumeLocationManifest m;
  m.set = "validation";
  m.index = 4;
  m.where = {-12.25, 47.5, 0.6};
  m.shape_id = "stoll2012-example2";
  m.ridges = 3;
  m.ridge_noise_mm = 0.15;
  m.probe_id = "x4-volume";
  m.apex_im = {0.5, -0.25, 1};
  m.size = {40, 32, 48};
  m.spacing = {0.301, 0.386, 0.314};
  m.origin_im = {-6.1, -5.9, 30.2};
  m.tip_direction_im = Eigen::Vector3d(0, std::cos(0.6), std::sin(0.6));
  m.shaft_radius_mm = 1.5;
  m.tracking.surface_radius_mm = 1.6;
  m.tracking.prior_sigma_mm = std::nullopt;
  m.tracking.seed = (uint64_t(7) << 24) | 3;
  for (int k = 0; k < 3; ++k) m.frames.push_back({VolumeFrameFile(k), 0.1 + 0.13 * k, 0.01 * k, 0.05 * k});
  return m;
}

TEST(VolumeRecording, ManifestRoundTripsEveryField) {
  testing::TempDir dir;
  const VolumeLocationManifest m = Sample();
  WriteVolumeManifest(dir.path(), m);
  const VolumeLocationManifest b = ReadVolumeManifest(dir.path());
  EXPECT_EQ(b.set, m.set);
  EXPECT_EQ(b.index, m.index);
  EXPECT_EQ(b.where.x, m.where.x);
  EXPECT_EQ(b.where.z, m.where.z);
  EXPECT_NEAR(b.where.phi, m.where.phi, 1e-15);  // stored in degrees
  EXPECT_EQ(b.shape_id, m.shape_id);
  EXPECT_EQ(b.ridges, m.ridges);
  EXPECT_EQ(b.ridge_noise_mm, m.ridge_noise_mm);
  EXPECT_EQ(b.probe_id, m.probe_id);
  EXPECT_EQ(b.apex_im, m.apex_im);
  EXPECT_EQ(b.size, m.size);
  EXPECT_EQ(b.spacing, m.spacing);
  EXPECT_EQ(b.origin_im, m.origin_im);
  EXPECT_NEAR((b.tip_direction_im - m.tip_direction_im).norm(), 0, 1e-15);
  EXPECT_EQ(b.shaft_radius_mm, m.shaft_radius_mm);
  EXPECT_EQ(b.tracking.surface_radius_mm, m.tracking.surface_radius_mm);
  EXPECT_EQ(b.tracking.prior_sigma_mm, std::nullopt);
  EXPECT_EQ(b.tracking.seed, m.tracking.seed);
  ASSERT_EQ(b.frames.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(b.frames[k].file, m.frames[k].file);
    EXPECT_EQ(b.frames[k].theta, m.frames[k].theta);
    EXPECT_EQ(b.frames[k].t, m.frames[k].t);
    EXPECT_EQ(b.frames[k].time_s, m.frames[k].time_s);
  }
  // The tracking the manifest asks for: its geometry and settings.
  const MarkerShape shape = ReadMarkerShapeFile(std::string(CALBENCH_FIXTURES_DIR) + "/markers/stoll2012-example2.json");
  const TurnTrackingOptions o = RecordedTrackingOptions(b, shape);
  EXPECT_EQ(o.tracker.detection.surface_radius_mm, 1.6);
  EXPECT_EQ(o.tracker.segmentation.seed, m.tracking.seed);
  EXPECT_FALSE(o.initial_ridges);
  VolumeLocationManifest with_prior = b;
  with_prior.tracking.prior_sigma_mm = 2;
  with_prior.tracking.surface_radius_mm = std::nullopt;
  const TurnTrackingOptions p = RecordedTrackingOptions(with_prior, shape);
  EXPECT_EQ(p.tracker.detection.surface_radius_mm, 1.5);  // the shaft's
  ASSERT_TRUE(p.initial_ridges);
  // Example 2's ridges alpha sin(theta + k 2 pi / 3) + k beta + alpha average to k beta + alpha.
  EXPECT_NEAR(p.initial_ridges->l[0], 1.0981, 1e-4);
  EXPECT_NEAR(p.initial_ridges->l[2], 2 * 3.9019 + 1.0981, 1e-4);
}

TEST(VolumeRecording, BadManifestFieldsAreNamedByPointer) {
  const auto expect = [](const std::function<void(nlohmann::json&)>& edit, const std::vector<std::string>& parts) {
    nlohmann::json j = VolumeManifestToJson(Sample());
    edit(j);
    try {
      VolumeManifestFromJson(j, "loc/manifest.json");
      ADD_FAILURE() << "no error for " << parts.front();
    } catch (const DocumentError& e) {
      for (const std::string& p : parts) EXPECT_THAT(e.what(), HasSubstr(p));
      EXPECT_THAT(e.what(), HasSubstr("loc/manifest.json"));
    }
  };
  expect([](auto& j) { j["kind"] = "ridge-recording"; }, {"/kind"});
  expect([](auto& j) { j["units"]["length"] = "m"; }, {"/units/length", "convert to mm"});
  expect([](auto& j) { j["set"] = "test"; }, {"/set", "calibration"});
  expect([](auto& j) { j["location"]["phi_deg"] = 90; }, {"/location/phi_deg"});
  expect([](auto& j) { j["volume"]["size"] = {40, 32}; }, {"/volume/size"});
  expect([](auto& j) { j["volume"]["spacing"][1] = 0; }, {"/volume/spacing/1"});
  expect([](auto& j) { j["instrument"]["tip_direction_im"] = {0, 0, 0}; }, {"/instrument/tip_direction_im", "zero"});
  expect([](auto& j) { j["frames"] = nlohmann::json::array(); }, {"/frames", "no frames"});
  expect([](auto& j) { j["frames"][2]["time_s"] = 0.05; }, {"/frames/2/time_s", "increase"});
  expect([](auto& j) { j["frames"][1]["file"] = "../other/frame-001.mha"; }, {"/frames/1/file", "inside"});
  expect([](auto& j) { j["tracking"]["seed"] = -1; }, {"/tracking/seed"});
  expect([](auto& j) { j.erase("shape"); }, {"shape"});
}

// Each frame is checked against the manifest's grid: a volume of another
// size, spacing (beyond 1e-4 relative) or origin (beyond 1e-3 mm) is named.
TEST(VolumeRecording, AFrameOffTheManifestsGridIsNamed) {
  const VolumeLocationManifest m = Sample();
  Volume v = Volume::Zeros(m.size, m.spacing, m.origin_im);
  EXPECT_NO_THROW(CheckRecordedGeometry(m, v, "f.mha"));
  v.spacing[2] *= 1 + 5e-5;  // a header's rounding
  EXPECT_NO_THROW(CheckRecordedGeometry(m, v, "f.mha"));
  const auto expect = [&](const Volume& bad, const std::string& what) {
    try {
      CheckRecordedGeometry(m, bad, "f.mha");
      ADD_FAILURE() << "no error for " << what;
    } catch (const VolumeError& e) {
      EXPECT_THAT(e.what(), AllOf(HasSubstr("f.mha"), HasSubstr(what), HasSubstr("the manifest says")));
    }
  };
  expect(Volume::Zeros({40, 32, 47}, m.spacing, m.origin_im), "size 40 x 32 x 47");
  expect(Volume::Zeros(m.size, {0.301, 0.386, 0.4}, m.origin_im), "spacing");
  expect(Volume::Zeros(m.size, m.spacing, m.origin_im + Eigen::Vector3d(0, 0, 0.01)), "origin");
  testing::TempDir dir;
  EXPECT_THROW(ListVolumeLocations(dir / "none"), VolumeRecordingError);
  try {
    ListVolumeLocations(dir.path());
    ADD_FAILURE() << "no error for an empty folder";
  } catch (const VolumeRecordingError& e) {
    EXPECT_THAT(e.what(), HasSubstr("no location folder with a manifest.json"));
  }
}

}  // namespace
}  // namespace calbench
