// cal-intrinsics as a process: what is refused before any detection or
// solve (output paths, exports a model cannot have, names a JSON document
// cannot hold, bad corners files), weak data said in the terminal and in
// results.warnings, and lens models whose calibration used to be lost.
// Cheap: corners.vnl inputs (the real set's corners, shipped in data/).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "libcal/camera/lens_model.h"
#include "libcal/intrinsics/corners_vnl.h"
#include "libcal/io/calibration_document.h"
#include "tests/apps/cal-intrinsics/run_app.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
using apptest::RunApp;
const std::string kReal = CALBENCH_REAL_DATA_DIR "/opencv-stereo-right";
const std::string kBoard = "--target chessboard-9x6-25mm ";

fs::path Fresh(const std::string& name) { return apptest::FreshDir("cal_intrinsics_checks", name); }

using apptest::Slurp;

bool Has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// The real set's 13 views (shared/data/real/opencv-stereo-right) as
// corners.vnl, detected by cal-intrinsics --write-corners and shipped, so
// that no test pays for detection (ctest runs each test in its own process).
const fs::path& RealCorners() {
  static const fs::path path = fs::path(CALBENCH_SOURCE_DIR) / "tests/apps/cal-intrinsics/data/opencv-stereo-right.vnl";
  return path;
}

// The first n views of the real corners.
fs::path RealCornersFirst(int n, const fs::path& dir) {
  const auto views = ReadCornersVnlFile(RealCorners().string(), 54, {640, 480});
  std::ofstream out(dir / "first.vnl");
  WriteCornersVnl(out, {views.begin(), views.begin() + n}, 54);
  return dir / "first.vnl";
}

std::string CornersArgs(const fs::path& corners) {
  return kBoard + "--corners " + corners.string() + " --imagersize 640 480 ";
}

// Nothing was detected or solved: the refusal came first.
void ExpectNoWork(const apptest::AppResult& r) {
  EXPECT_FALSE(Has(r.output, "detections")) << r.output;
  EXPECT_FALSE(Has(r.output, "RMS reprojection error")) << r.output;
}

// --- outputs: checked before any work, written all or none ---------------------

TEST(CalIntrinsicsChecks, OutputInAMissingFolderIsRefusedFirstNamingIt) {
  const fs::path d = Fresh("missing-folder");
  const auto r = RunApp(CornersArgs(RealCorners()) + "-o " + (d / "no" / "cam.json").string(), d);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_TRUE(Has(r.output, "-o " + (d / "no" / "cam.json").string() + ": the folder " +
                                (d / "no").string() + " does not exist")) << r.output;
  EXPECT_FALSE(Has(r.output, "mrcal-tmp")) << r.output;
  ExpectNoWork(r);
}

TEST(CalIntrinsicsChecks, SecondaryOutputInAMissingFolderLeavesNothingWritten) {
  const fs::path d = Fresh("missing-folder-2");
  const auto r = RunApp(CornersArgs(RealCorners()) + "-o " + (d / "cam.json").string() +
                            " --cameramodel " + (d / "no" / "cam.cameramodel").string(), d);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_TRUE(Has(r.output, "--cameramodel")) << r.output;
  ExpectNoWork(r);
  EXPECT_FALSE(fs::exists(d / "cam.json"));
}

TEST(CalIntrinsicsChecks, OutputThatIsADirectoryIsRefusedFirst) {
  const fs::path d = Fresh("dir-output");
  fs::create_directory(d / "cam.json");
  const auto r = RunApp(CornersArgs(RealCorners()) + "-o " + (d / "cam.json").string() + " --force", d);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_TRUE(Has(r.output, "cam.json: is a directory")) << r.output;
  ExpectNoWork(r);
}

TEST(CalIntrinsicsChecks, TwoOutputsOnOneFileAreRefused) {
  const fs::path d = Fresh("same-file");
  const auto r = RunApp(CornersArgs(RealCorners()) + "-o " + (d / "cam.json").string() +
                            " --ros-yaml " + (d / "." / "cam.json").string(), d);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_TRUE(Has(r.output, "is the same file as -o")) << r.output;
  ExpectNoWork(r);
}

TEST(CalIntrinsicsChecks, SplinedModelWithOpenCvOrRosExportIsRefusedBeforeSolving) {
  const fs::path d = Fresh("splined-export");
  const std::string splined = "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=8_Ny=6_fov_x_deg=80";
  for (const char* option : {"--opencv-yaml", "--ros-yaml"}) {
    const auto r = RunApp(CornersArgs(RealCorners()) + "--lensmodel " + splined + " -o " +
                              (d / "cam.json").string() + " --cameramodel " +
                              (d / "cam.cameramodel").string() + " " + option + " " +
                              (d / "x.yaml").string(), d);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_TRUE(Has(r.output, std::string(option) + ": " + splined + " has no OpenCV/ROS equivalent"))
        << r.output;
    ExpectNoWork(r);
    EXPECT_FALSE(fs::exists(d / "cam.json"));
    EXPECT_FALSE(fs::exists(d / "cam.cameramodel"));
  }
}

// JSON text is UTF-8; the document records the command line and the image
// names. Refused upfront (decided: no lossy or private escaping of names).
TEST(CalIntrinsicsChecks, NonUtf8OutputPathOrImageNameIsRefusedFirst) {
  const fs::path d = Fresh("utf8");
  const auto out = RunApp(CornersArgs(RealCorners()) + "-o '" + (d / "cam\xff.json").string() + "'", d);
  EXPECT_EQ(out.status, 2) << out.output;
  EXPECT_TRUE(Has(out.output, "cam\\xff.json' is not valid UTF-8")) << out.output;
  ExpectNoWork(out);

  fs::create_directory(d / "images");
  fs::copy_file(kReal + "/right01.jpg", d / "images" / "right\xe9.jpg");
  const auto image = RunApp(kBoard + "--images " + (d / "images").string() + " -o " +
                                (d / "cam.json").string(), d);
  EXPECT_EQ(image.status, 2) << image.output;
  EXPECT_TRUE(Has(image.output, "image name '" + (d / "images").string() + "/right\\xe9.jpg' is not valid UTF-8"))
      << image.output;
  EXPECT_FALSE(Has(image.output, "corners")) << image.output;  // nothing detected
  EXPECT_FALSE(fs::exists(d / "cam.json"));
}

TEST(CalIntrinsicsChecks, ModelTheSolverCannotSolveIsRefusedBeforeWork) {
  const fs::path d = Fresh("cahvore");
  const auto r = RunApp(CornersArgs(RealCorners()) + "--lensmodel LENSMODEL_CAHVORE_linearity=0.00 -o " +
                            (d / "cam.json").string(), d);
  EXPECT_EQ(r.status, 2) << r.output;  // was: mrcal's assertion, SIGABRT
  EXPECT_TRUE(Has(r.output, "cannot be solved for")) << r.output;
  ExpectNoWork(r);
  const auto cv = RunApp(CornersArgs(RealCorners()) + "--solver opencv --lensmodel LENSMODEL_CAHVOR -o " +
                             (d / "cam.json").string(), d);
  EXPECT_EQ(cv.status, 2) << cv.output;  // was: 1, after reading the corners
  EXPECT_TRUE(Has(cv.output, "--solver opencv supports LENSMODEL_OPENCV4, 5 and 8, not LENSMODEL_CAHVOR"))
      << cv.output;
  ExpectNoWork(cv);
}

// --- models whose calibration the document writer refused ---------------------

// CAHVOR's covariance came out asymmetric by 2e-4, LATLON's with an
// eigenvalue of -1e-3: the document refused them after the solve.
TEST(CalIntrinsicsChecks, CahvorAndLatlonCalibrationsAreWrittenWithTheirCovariance) {
  for (const std::string model : {"LENSMODEL_CAHVOR", "LENSMODEL_LATLON"}) {
    const fs::path d = Fresh("model-" + model);
    const auto r = RunApp(CornersArgs(RealCorners()) + "--lensmodel " + model + " -o " +
                              (d / "cam.json").string() + " --cameramodel " +
                              (d / "cam.cameramodel").string(), d);
    ASSERT_EQ(r.status, 0) << model << "\n" << r.output;
    const CalibrationDocument doc = ReadDocument(d / "cam.json");
    ASSERT_EQ(doc.cameras.size(), 1u);
    EXPECT_EQ(doc.cameras[0].lensmodel, model);
    ASSERT_TRUE(doc.cameras[0].intrinsics_covariance);
    // fx's sigma: positive and small against fx (a few px on ~540 px).
    const double sfx = std::sqrt((*doc.cameras[0].intrinsics_covariance)(0, 0));
    EXPECT_GT(sfx, 0.01);
    EXPECT_LT(sfx, 0.02 * doc.cameras[0].intrinsics[0]);
    EXPECT_TRUE(Has(Slurp(d / "cam.cameramodel"), model));
  }
}

// A spline without regularisation: its edge knots see no corner, J'J is
// singular and the old covariance (asymmetric by 20 %) made the document
// refuse the whole calibration. It is written, without a covariance, and
// says why.
TEST(CalIntrinsicsChecks, SplinedCalibrationWithSingularJtJIsWrittenWithoutCovariance) {
  const fs::path d = Fresh("splined-singular");
  const std::string model = "LENSMODEL_SPLINED_STEREOGRAPHIC_order=2_Nx=12_Ny=9_fov_x_deg=80";
  const auto r = RunApp(CornersArgs(RealCorners()) + "--lensmodel " + model +
                            " --skip-regularization --cross-check -o " + (d / "cam.json").string(), d);
  ASSERT_EQ(r.status, 0) << r.output;
  const CalibrationDocument doc = ReadDocument(d / "cam.json");
  EXPECT_EQ(doc.cameras.at(0).lensmodel, model);
  EXPECT_EQ(doc.cameras.at(0).intrinsics.size(), 4u + 2 * 12 * 9);
  EXPECT_FALSE(doc.cameras.at(0).intrinsics_covariance);
  EXPECT_LT(doc.cameras.at(0).rms_px, 0.2);  // the real set's corners fit to ~0.09 px
  EXPECT_TRUE(Has(r.output, "WARNING [no_uncertainty]: J'J is singular")) << r.output;
  const auto& w = doc.results.at("warnings");
  bool found = false;
  for (const auto& x : w) found = found || x.at("code") == "no_uncertainty";
  EXPECT_TRUE(found) << w.dump();
}

// --- weak data ------------------------------------------------------------------

nlohmann::json Warnings(const fs::path& doc) {
  return ReadDocument(doc).results.at("warnings");
}

bool HasCode(const nlohmann::json& warnings, const std::string& code) {
  for (const auto& w : warnings)
    if (w.at("code") == code && !w.at("message").get<std::string>().empty()) return true;
  return false;
}

TEST(CalIntrinsicsChecks, FewViewsForTheModelAreWarnedInTerminalAndDocument) {
  const fs::path d = Fresh("few-views");
  const auto r = RunApp(CornersArgs(RealCornersFirst(6, d)) + "-o " + (d / "cam.json").string(), d);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(Has(r.output, "WARNING [few_views]: 6 views of ~54 corners for LENSMODEL_OPENCV5 (9 "
                            "intrinsics): a trustworthy solve needs at least 10 views")) << r.output;
  EXPECT_TRUE(HasCode(Warnings(d / "cam.json"), "few_views"));
}

TEST(CalIntrinsicsChecks, SmallValidRegionIsWarnedAtTheStatedShare) {
  // The real set's region (mrcal's criterion, sigma < 1 x observation
  // sigma) is ~6% of the imager.
  const fs::path d = Fresh("valid-region");
  const auto r = RunApp(CornersArgs(RealCorners()) + "-o " + (d / "cam.json").string(), d);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(Has(r.output, "WARNING [small_valid_region]")) << r.output;
  EXPECT_TRUE(Has(r.output, "under 50%")) << r.output;
  const auto w = Warnings(d / "cam.json");
  EXPECT_TRUE(HasCode(w, "small_valid_region"));
  EXPECT_FALSE(HasCode(w, "few_views"));  // 13 views of 54 corners are enough for OPENCV5

  const auto low = RunApp(CornersArgs(RealCorners()) + "--min-valid-region 0.01 -o " +
                              (d / "low.json").string(), d);
  ASSERT_EQ(low.status, 0) << low.output;
  EXPECT_FALSE(Has(low.output, "small_valid_region")) << low.output;
  EXPECT_FALSE(HasCode(Warnings(d / "low.json"), "small_valid_region"));
}

// The case: the real set's halves differ by 0.81 px where their own
// uncertainty predicts ~0.36 px.
TEST(CalIntrinsicsChecks, CrossCheckBeyondItsUncertaintyIsADisagreement) {
  const fs::path d = Fresh("cross-disagree");
  const auto r = RunApp(CornersArgs(RealCorners()) + "--cross-check -o " + (d / "cam.json").string(), d);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(Has(r.output, ": DISAGREE")) << r.output;
  EXPECT_TRUE(Has(r.output, "WARNING [cross_check_disagrees]")) << r.output;
  const CalibrationDocument doc = ReadDocument(d / "cam.json");
  const auto& c = doc.results.at("cross_check_halves");
  EXPECT_EQ(c.at("verdict"), "disagree");
  EXPECT_GT(c.at("rms_px").get<double>(), 2 * c.at("expected_rms_px").get<double>());
  EXPECT_TRUE(HasCode(doc.results.at("warnings"), "cross_check_disagrees"));
}

// Corners of a known OPENCV5 camera with 0.1 px Gaussian noise: the model
// fits, so the halves agree within their uncertainty.
TEST(CalIntrinsicsChecks, CrossCheckOfConsistentDataAgrees) {
  const fs::path d = Fresh("cross-agree");
  const LensModel cam = NeedlePaperCamera();
  std::mt19937 rng(9);
  std::normal_distribution<double> noise(0, 0.1);
  std::vector<CornersVnlView> views;
  for (int v = 0; v < 24; ++v) {
    const double ax = 0.5 * std::sin(v * 1.7), ay = 0.5 * std::cos(v * 2.3);
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(ax, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(ay, Eigen::Vector3d::UnitY())).toRotationMatrix();
    const Eigen::Vector3d t(60 * std::sin(v * 0.9) - 100, 40 * std::cos(v * 1.3) - 60, 450 + 8 * v);
    BoardDetection det;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 9; ++c) {
        const Eigen::Vector2d q = cam.Project(R * Eigen::Vector3d(c * 25.0, r * 25.0, 0) + t) +
                                  Eigen::Vector2d(noise(rng), noise(rng));
        const bool seen = q.x() >= 0 && q.y() >= 0 && q.x() <= cam.imager().width - 1 &&
                          q.y() <= cam.imager().height - 1;
        det.pixels.push_back(seen ? q : Eigen::Vector2d(-1, -1));
        det.weights.push_back(seen ? 1 : 0);
      }
    views.push_back({"v" + std::to_string(v) + ".png", det});
  }
  {
    std::ofstream out(d / "corners.vnl");
    WriteCornersVnl(out, views, 54);
  }
  const auto r = RunApp(kBoard + "--corners " + (d / "corners.vnl").string() + " --imagersize " +
                            std::to_string(cam.imager().width) + " " + std::to_string(cam.imager().height) +
                            " --cross-check -o " + (d / "cam.json").string(), d);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(Has(r.output, ": AGREE")) << r.output;
  const CalibrationDocument doc = ReadDocument(d / "cam.json");
  EXPECT_EQ(doc.results.at("cross_check_halves").at("verdict"), "agree");
  EXPECT_FALSE(HasCode(doc.results.at("warnings"), "cross_check_disagrees"));
}

// --- bad corners files: named, with what is wrong -------------------------------

TEST(CalIntrinsicsChecks, BadCornersInputsAreNamedWithWhatIsWrong) {
  const fs::path d = Fresh("bad-corners");
  std::ofstream(d / "empty.vnl") << "";
  fs::create_directory(d / "folder.vnl");
  {
    std::ofstream far(d / "far.vnl");
    far << "# filename x y level\n";
    for (int i = 0; i < 54; ++i) far << "a.png " << (i == 7 ? 1e6 : 10.0 + i) << " 20 0\n";
  }
  {
    std::ofstream level(d / "level.vnl");
    for (int i = 0; i < 54; ++i) level << "a.png " << 10 + i << " 20 " << (i == 3 ? 40 : 0) << "\n";
  }
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"empty.vnl", "empty.vnl: has no corner lines (empty, or comments only)"},
      {"folder.vnl", "folder.vnl: is a directory"},
      {"far.vnl", "far.vnl:9: corner (1e+06, 20) lies off the 640x480 imager"},
      {"level.vnl", "level.vnl:4: level 40 is not a decimation level"}};
  for (const auto& [file, message] : cases) {
    const auto r = RunApp(CornersArgs(d / file) + "-o " + (d / "cam.json").string(), d);
    EXPECT_EQ(r.status, 1) << file << "\n" << r.output;
    EXPECT_TRUE(Has(r.output, message)) << file << "\n" << r.output;
    EXPECT_FALSE(Has(r.output, "usable view")) << r.output;
    EXPECT_FALSE(fs::exists(d / "cam.json"));
  }
}

}  // namespace
}  // namespace calbench
