// The simulated needle bench the needle protocols share: the bench file's
// "needle_camera" section, the twin's frame and the tracker that measures it.
#include "rigs/protocol/needle_bench.h"

#include <gtest/gtest.h>


#include "tests/rigs/protocol/needle_test_bench.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs {
namespace {

using nlohmann::json;
using testing::TempDir;

std::string ErrorOf(const json& bench) {
  try {
    ReadNeedleCameraBench(bench, "bench.json");
  } catch (const BenchError& e) {
    return e.what();
  }
  return "";
}

// The shipped bench: the needle paper's camera, mounted as mirror-sim.json
// renders it (so the session's cal-mirror document applies), the 1.3 mm
// needle with 1 cm bands, and the tracker's markings from it.
TEST(NeedleBench, ShippedBenchIsThePaperCameraOnTheMirrorBenchMount) {
  const json bench = testing::NeedleSimBench();
  const NeedleCameraBench b = ReadNeedleCameraBench(bench, "needle-sim.json");
  EXPECT_EQ(b.camera, "needle-paper");
  EXPECT_EQ(b.true_lens.intrinsics(), NeedlePaperCamera().intrinsics());
  const json mirror = testing::ShippedBenchJson("mirror-sim");
  const RigidTransform mount = testing::TrueMount({{"needle_camera", {{"T_transducer_camera", mirror["T_transducer_camera"]}}}});
  EXPECT_LT((b.T_transducer_camera.matrix() - mount.matrix()).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(b.needle.diameter_mm, 1.3);
  EXPECT_DOUBLE_EQ(b.tracker.track.markings.tip_to_first_edge_mm, 10);
  ASSERT_EQ(b.tracker.track.markings.spacings_mm.size(), 17u);  // 18 edges of 9 bands
  for (double d : b.tracker.track.markings.spacings_mm) EXPECT_DOUBLE_EQ(d, 10);
  EXPECT_DOUBLE_EQ(b.tracker.track.needle_radius_mm, 0.65);
}

TEST(NeedleBench, MissingSectionUnknownMembersAndBadValuesNameTheFileAndPath) {
  json bench = testing::NeedleSimBench();
  bench.erase("needle_camera");
  EXPECT_NE(ErrorOf(bench).find("bench.json"), std::string::npos);
  EXPECT_NE(ErrorOf(bench).find("needle_camera"), std::string::npos) << ErrorOf(bench);
  bench = testing::NeedleSimBench();
  bench["needle_camera"]["needle"]["diamter_mm"] = 1.3;
  EXPECT_NE(ErrorOf(bench).find("/needle_camera/needle/diamter_mm"), std::string::npos) << ErrorOf(bench);
  bench = testing::NeedleSimBench();
  bench["needle_camera"]["camera"] = "no-such-camera.json";
  EXPECT_NE(ErrorOf(bench).find("/needle_camera/camera"), std::string::npos) << ErrorOf(bench);
  bench = testing::NeedleSimBench();
  bench["needle_camera"]["render"]["samples_per_axis"] = 0;
  EXPECT_NE(ErrorOf(bench).find("/needle_camera/render/samples_per_axis"), std::string::npos) << ErrorOf(bench);
}

// One rendered frame through the tracker loaded from the documents: the
// tip within 0.3 mm of the truth (the tracker's edge points are good to
// ~0.3 px, ~0.02 mm at 100 mm; the tip's error along the needle is the
// larger: the closed form's depth from 4-6 edges); without the needle,
// no needle and the reason.
TEST(NeedleBench, TheTrackerFindsTheRenderedNeedleTipAndNoNeedleWithoutIt) {
  TempDir dir;
  const json bench = testing::CheapBench();
  const NeedleCameraBench b = ReadNeedleCameraBench(bench, "bench.json");
  const ChainCalibrations cal = testing::WriteNeedleCalibrations(dir / "cal", NeedlePaperCamera(), b.T_transducer_camera);
  const NeedleCameraTracker tracker(cal, b.tracker);
  NeedleBenchCamera twin(b);
  const Eigen::Vector3d tip(-25, 2, 100), direction = Eigen::Vector3d(0.94, 0.05, -0.34).normalized();
  Scene backboard;  // a light board behind the needle (as the pivot stand's)
  ClutterPlane board;
  board.T_camera_plane = RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 150));
  board.rect = {-300, -300, 300, 300};
  board.base_albedo = 0.7;
  backboard.AddClutter(board);
  const NeedleBenchCamera::Shot shot = twin.Render(backboard, b.NeedleAt(tip, direction), 1);
  ASSERT_TRUE(shot.needle.has_value());
  const track_needle::FrameResult r = tracker.Track("frame 1", shot.image);
  ASSERT_TRUE(r.found) << r.reason;
  EXPECT_GE(r.edge_points_px.size(), 4u);
  EXPECT_LT((r.pose.tip_camera - tip).norm(), 0.3) << r.pose.tip_camera.transpose();
  EXPECT_LT(std::acos(std::min(1.0, r.pose.direction_camera.dot(direction))), 0.01);
  const track_needle::FrameResult none = tracker.Track("frame 2", twin.Render(backboard, std::nullopt, 2).image);
  EXPECT_FALSE(none.found);
  EXPECT_NE(none.reason.find("no needle"), std::string::npos) << none.reason;
}

// The documents are the tracker's, checked as track-needle checks them: a
// camera-to-transducer document made with another camera is refused.
TEST(NeedleBench, ACameraToTransducerDocumentOfAnotherCameraIsRefused) {
  TempDir dir;
  const ChainCalibrations cal = testing::WriteNeedleCalibrations(dir / "cal", NeedlePaperCamera(), RigidTransform());
  std::vector<double> other = NeedlePaperCamera().intrinsics();
  other[0] += 30;
  ChainCalibrations mixed = testing::WriteNeedleCalibrations(
      dir / "other", LensModel(NeedlePaperCamera().name(), other, NeedlePaperCamera().imager()), RigidTransform());
  mixed.camera_intrinsics = cal.camera_intrinsics;
  try {
    NeedleCameraTracker tracker(mixed, NeedleTrackerSettings{});
    FAIL() << "accepted";
  } catch (const track_needle::CalibrationRefused& e) {
    EXPECT_NE(std::string(e.what()).find(mixed.camera_to_transducer.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("other intrinsics"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace calbench::rigs
