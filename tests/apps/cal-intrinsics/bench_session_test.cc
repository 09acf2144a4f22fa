// cal-intrinsics --bench sim as a process: the guided session runs
// unattended (the pose generator is the operator), rejects a repeated and
// a defocused view, stops at the uncertainty target, and writes intrinsics
// consistent with the twin's true lens model.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "libcal/camera/lens_model.h"
#include "libcal/io/calibration_document.h"
#include "tests/apps/cal-intrinsics/run_app.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
using Result = apptest::AppResult;
using apptest::RunApp;

// The session's report of the step that starts with the line before
// marker, up to the next "[n] please show" prompt.
std::string StepWith(const std::string& out, const std::string& marker) {
  const std::size_t at = out.find(marker);
  if (at == std::string::npos) return {};
  const std::size_t begin = out.rfind("\n[", at);
  const std::size_t end = out.find("\n[", at);
  return out.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
}

TEST(CalIntrinsicsBench, SimulatedSessionRejectsMistakesAndStopsAtTarget) {
  const fs::path d = fs::path(CALBENCH_BINARY_DIR) / "cal_intrinsics_app" / "bench";
  fs::remove_all(d);
  fs::create_directories(d);
  const double target_px = 0.15;
  const Result r = RunApp("--bench sim --bench-sim-mistakes --target chessboard-10x7-30mm --bench-target " +
                              std::to_string(target_px) + " -o " + (d / "cam.json").string(),
                          d);
  ASSERT_EQ(r.status, 0) << r.output;

  // Both mistakes are shown once and rejected for the right reason. (The
  // margin for blur is thin: SharpnessScore, a Laplacian variance, of a
  // defocused view sits at the read-noise floor, ~20 x 2^2 = 80, against a
  // threshold of half the first view's score, ~86 here.)
  const std::string repeated = StepWith(r.output, "(simulated operator shows the previous pose again)");
  ASSERT_FALSE(repeated.empty()) << r.output;
  EXPECT_NE(repeated.find("rejected: nearly the same as an earlier view"), std::string::npos) << repeated;
  const std::string defocused = StepWith(r.output, "(simulated operator shows the next pose out of focus)");
  ASSERT_FALSE(defocused.empty()) << r.output;
  EXPECT_NE(defocused.find("rejected: blurred"), std::string::npos) << defocused;
  // The same pose, shown sharp next, is accepted.
  const std::size_t after_blur = r.output.find(defocused) + defocused.size();
  EXPECT_NE(r.output.find("accepted:", after_blur), std::string::npos);
  EXPECT_LT(r.output.find("accepted:", after_blur), r.output.find("\n[", after_blur + 1)) << r.output;

  // It stopped because the target was reached, not because the poses ran out.
  EXPECT_NE(r.output.find("target reached: done"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("pose list exhausted"), std::string::npos) << r.output;

  const CalibrationDocument doc = ReadDocument(d / "cam.json");
  const double centre = doc.results.at("uncertainty").at("centre_px").get<double>();
  EXPECT_GT(centre, 0);
  EXPECT_LE(centre, target_px);

  // Every intrinsic within 3 sigma (the document's covariance) of the
  // twin's truth, the needle paper's camera.
  const LensModel truth = NeedlePaperCamera();
  ASSERT_EQ(doc.cameras.size(), 1u);
  const CameraRecord& cam = doc.cameras[0];
  EXPECT_EQ(cam.lensmodel, truth.name());
  ASSERT_EQ(cam.intrinsics.size(), truth.intrinsics().size());
  ASSERT_TRUE(cam.intrinsics_covariance.has_value());
  for (std::size_t i = 0; i < cam.intrinsics.size(); ++i) {
    const double sigma = std::sqrt((*cam.intrinsics_covariance)(Eigen::Index(i), Eigen::Index(i)));
    EXPECT_LE(std::abs(cam.intrinsics[i] - truth.intrinsics()[i]), 3 * sigma)
        << "intrinsic " << i << ": " << cam.intrinsics[i] << " vs true " << truth.intrinsics()[i]
        << ", sigma " << sigma;
  }
}

// A bench file whose one camera is a CaptureCamera.
fs::path WriteCameraBench(const fs::path& dir, const std::string& backend, const std::string& device) {
  const fs::path file = dir / "bench.json";
  std::ofstream(file) << R"({"bench": "test-camera", "devices": {"bench_camera": {"type": "camera", "backend": ")"
                      << backend << R"(", "device": ")" << device << R"(", "nominal_focal_px": 530}}})";
  return file;
}

TEST(CalIntrinsicsBench, AbsentCameraIsAnErrorNamingItAndWritesNothing) {
  const fs::path d = fs::path(CALBENCH_BINARY_DIR) / "cal_intrinsics_app" / "bench-absent";
  fs::remove_all(d);
  fs::create_directories(d);
  const fs::path bench = WriteCameraBench(d, "v4l2", "/dev/video-calbench-absent");
  const Result r = RunApp("--bench " + bench.string() + " --target chessboard-9x6-25mm -o " +
                              (d / "cam.json").string() + " < /dev/null",
                          d);
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("bench_camera"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("/dev/video-calbench-absent"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "cam.json"));
}

// The operator loop of a real camera, with the camera replaced by the
// recorded opencv-stereo-right views (an image sequence) and the operator
// by 13 Enter presses then the end of input.
TEST(CalIntrinsicsBench, RecordedCameraSessionCalibratesTheRealViews) {
  const fs::path d = fs::path(CALBENCH_BINARY_DIR) / "cal_intrinsics_app" / "bench-recorded";
  fs::remove_all(d);
  fs::create_directories(d / "seq");
  int n = 0;
  std::vector<fs::path> real;
  for (const auto& e : fs::directory_iterator(CALBENCH_REAL_DATA_DIR "/opencv-stereo-right"))
    if (e.path().extension() == ".jpg") real.push_back(e.path());
  std::sort(real.begin(), real.end());
  for (const fs::path& p : real) {
    char name[32];
    std::snprintf(name, sizeof name, "v%02d.jpg", n++);
    fs::copy_file(p, d / "seq" / name);
  }
  ASSERT_EQ(n, 13);
  std::ofstream(d / "enter.txt") << std::string(13, '\n');
  const fs::path bench = WriteCameraBench(d, "image_sequence", (d / "seq" / "v%02d.jpg").string());
  const Result r = RunApp("--bench " + bench.string() + " --target chessboard-9x6-25mm --lensmodel LENSMODEL_OPENCV5 "
                          "--bench-target 0.001 -o " + (d / "cam.json").string() + " < " + (d / "enter.txt").string(),
                          d);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("[1] please show:"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("stopped by the operator"), std::string::npos) << r.output;
  const CalibrationDocument doc = ReadDocument(d / "cam.json");
  EXPECT_GE(doc.results.at("views_used").get<int>(), 12);
  ASSERT_EQ(doc.cameras.size(), 1u);
  // As calibrated from the same images as files (real_data_test.cc):
  // RMS 0.13 px, fx 536.7 px.
  EXPECT_LT(doc.cameras[0].rms_px, 0.25);
  EXPECT_NEAR(doc.cameras[0].intrinsics[0], 536.7, 5.4);
}

}  // namespace
}  // namespace calbench
