// cal-intrinsics --bench sim as a process: the guided session runs
// unattended (the pose generator is the operator), rejects a repeated and
// a defocused view, stops at the uncertainty target, and writes intrinsics
// consistent with the twin's true lens model.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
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

}  // namespace
}  // namespace calbench
