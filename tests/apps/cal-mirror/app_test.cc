// cal-mirror end to end: image folders in, documents out, and every bad
// input refused with a per-image message, a non-zero exit and no file.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <cmath>
#include <numbers>
#include <optional>
#include <string>

#include "apps/cal-mirror/inputs.h"
#include "apps/cal-mirror/render.h"
#include "libcal/camera/opencv_api.h"
#include "libcal/intrinsics/exports.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/provenance.h"
#include "libcal/mirror/refinement.h"
#include "libcal/mirror/simulation.h"
#include "tests/libcal/report/report_checks.h"
#include "tests/apps/cal-intrinsics/run_app.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;

const fs::path kFixtures = CALBENCH_FIXTURES_DIR;
const fs::path kApp = fs::path(CALBENCH_BINARY_DIR) / "apps/cal-mirror/cal-mirror";

using Result = apptest::AppResult;

Result RunApp(const std::string& args) { return apptest::RunPiped(kApp.string(), args); }

class CalMirrorApp : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("cal-mirror-test-" + std::to_string(getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_ / "good");
    WriteCameraDocument();
    // Renders the bench once; its images are the good set.
    const Result r = RunApp("--bench mirror-sim -o " + (*dir_ / "bench.json").string() +
                            " --save-images " + (*dir_ / "good").string());
    ASSERT_EQ(r.status, 0) << r.output;
    bench_output_ = new std::string(r.output);
    BuildRig();
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete rig_;
    delete bench_output_;
  }

  // A camera-intrinsics document of the needle paper's camera, optionally
  // with fx and fy off by `focal_error_px`, an image size and a covariance.
  static void WriteCameraDocument(const fs::path& file = *dir_ / "camera.json",
                                  double focal_error_px = 0,
                                  std::optional<Eigen::MatrixXd> covariance = std::nullopt,
                                  ImagerSize imager = NeedlePaperCamera().imager()) {
    const LensModel lens = NeedlePaperCamera();
    std::vector<double> intrinsics = lens.intrinsics();
    intrinsics[0] += focal_error_px;
    intrinsics[1] += focal_error_px;
    CalibrationDocument doc;
    doc.kind = DocumentKind::kCameraIntrinsics;
    doc.frames = {{"camera", "test camera"}};
    doc.cameras.push_back({"camera", "camera", lens.name(), intrinsics, {imager.width, imager.height},
                           covariance, 0.1});
    ProvenanceRequest req;
    req.tool = "cal-mirror-test";
    doc.provenance = MakeProvenance(req);
    WriteDocument(file, doc);
  }

  // The intrinsics covariance of a camera calibrated from a few dozen views:
  // 1-sigma 1 px on fx, fy, 0.6 px on cx, cy, small on the distortion.
  static Eigen::MatrixXd CameraCovariance(double focal_sigma_px = 1.0) {
    Eigen::VectorXd sigma(9);
    sigma << focal_sigma_px, focal_sigma_px, 0.6, 0.6, 2e-3, 8e-3, 1e-4, 1e-4, 1e-2;
    return sigma.cwiseAbs2().asDiagonal();
  }

  static void BuildRig() {
    const MirrorBenchFile bench = LoadMirrorBench(kFixtures / "benches/mirror-sim.json");
    const TransducerFixture t = LoadTransducerFixture(kFixtures / "transducers/transducer-sim-linear.json");
    const MirrorFixtureSpec m = LoadMirrorFixture(kFixtures / "mirrors/mirror-back-silvered-2mm.json");
    MirrorSetup setup{NeedlePaperCamera(),
                      LoadGridFixture(kFixtures / "targets/mirror-board-6x8-5mm.json").grid,
                      LoadGridFixture(kFixtures / "targets/transducer-board-5x5-10mm.json").grid,
                      m.spec};
    rig_ = new MirrorRig(MakeBenchRig(bench, setup, t));
    truth_ = rig_->T_camera_transducerboard;
    T_transducer_board_ = t.T_transducer_board;
  }

  // A folder with the first n good images plus extra rendered ones.
  static fs::path Folder(const std::string& name, int n) {
    const fs::path f = *dir_ / name;
    fs::create_directories(f);
    for (int i = 0; i < n; ++i) {
      const std::string file = "pose-" + std::to_string(i) + ".png";
      fs::copy_file(*dir_ / "good" / file, f / file, fs::copy_options::overwrite_existing);
    }
    return f;
  }

  static void RenderInto(const fs::path& file, const RigidTransform& T_camera_mirror,
                         SceneContents contents) {
    MirrorBenchRenderer r(NeedlePaperCamera(), *rig_, {});
    r.Render({T_camera_mirror}, contents);
    WriteImage(file.string(), r.Image(0, 7));
  }

  static std::string ImageArgs(const fs::path& folder, const fs::path& out,
                               const std::string& transducer = "transducer-sim-linear") {
    return "--images " + folder.string() + " --mirror mirror-back-silvered-2mm --transducer " +
           transducer + " --camera " + (*dir_ / "camera.json").string() + " -o " + out.string();
  }

  static RigidTransform GoodPose() {
    return GenerateMirrorPoses(NeedlePaperCamera(), *rig_, {.num_poses = 1, .seed = 99}).front();
  }

  static fs::path* dir_;
  static std::string* bench_output_;
  static MirrorRig* rig_;
  static RigidTransform truth_, T_transducer_board_;
};

fs::path* CalMirrorApp::dir_ = nullptr;
std::string* CalMirrorApp::bench_output_ = nullptr;
MirrorRig* CalMirrorApp::rig_ = nullptr;
RigidTransform CalMirrorApp::truth_, CalMirrorApp::T_transducer_board_;

TEST_F(CalMirrorApp, CalibratesFromAnImageFolderAndRefusesToOverwrite) {
  const fs::path out = *dir_ / "images.json";
  const Result r = RunApp(ImageArgs(*dir_ / "good", out));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("[10/10]"), std::string::npos) << r.output;
  const CalibrationDocument doc = ReadDocument(out);
  EXPECT_EQ(doc.kind, DocumentKind::kCameraToTransducer);
  const NamedTransform* board = doc.FindTransform("T_camera_transducerboard");
  const NamedTransform* transducer = doc.FindTransform("T_camera_transducer");
  ASSERT_TRUE(board && transducer && board->covariance);
  const TransformError e = CompareTransforms(board->transform, truth_);
  EXPECT_LT(e.translation_mm, 0.2);
  EXPECT_LT(e.rotation_rad, 0.002);
  EXPECT_LT(CompareTransforms(transducer->transform * T_transducer_board_, board->transform)
                .translation_mm,
            1e-9);
  EXPECT_EQ(doc.residuals.size(), 2u);
  EXPECT_FALSE(doc.provenance.inputs.empty());

  const Result again = RunApp(ImageArgs(*dir_ / "good", out));
  EXPECT_EQ(again.status, 1);
  EXPECT_NE(again.output.find("exists"), std::string::npos) << again.output;
}

// --camera takes each camera format (libcal/io/camera_model_reader.h),
// found from the content: our exports of the bench's camera as .cameramodel,
// OpenCV YAML and ROS camera_info give the same camera and so the same
// result as the calbench document, and a file that is no camera model is
// refused naming it.
TEST_F(CalMirrorApp, CameraInEveryFormatGivesTheSameResult) {
  const LensModel lens = NeedlePaperCamera();
  OpenCvCalibrationYaml y;
  y.image_width = lens.imager().width, y.image_height = lens.imager().height;
  y.fx = lens.fx(), y.fy = lens.fy(), y.cx = lens.cx(), y.cy = lens.cy();
  y.distortion = *OpenCvDistortion(lens);
  const std::vector<std::pair<std::string, std::string>> files = {
      {"camera.cameramodel", MrcalCameramodelText(lens)},
      {"opencv.yaml", OpenCvCalibrationYamlText(y)},
      {"ros.yaml", *RosCameraInfoYaml(lens, "camera")}};
  const fs::path images = Folder("formats", 3);
  const auto run = [&](const fs::path& camera, const std::string& out) {
    return RunApp("--images " + images.string() + " --mirror mirror-back-silvered-2mm --transducer "
                  "transducer-sim-linear --camera " + camera.string() + " -o " + (*dir_ / out).string());
  };
  const Result reference = run(*dir_ / "camera.json", "formats-document.json");
  ASSERT_EQ(reference.status, 0) << reference.output;
  const CalibrationDocument reference_doc = ReadDocument(*dir_ / "formats-document.json");
  const RigidTransform T = reference_doc.FindTransform("T_camera_transducerboard")->transform;
  // Every frame's axes are in the document, the transducer's from its fixture.
  for (const FrameRecord& f : reference_doc.frames) EXPECT_TRUE(f.axes) << f.name;
  EXPECT_EQ(reference_doc.FindFrame("camera")->axes, CameraFrameAxes());
  EXPECT_EQ(reference_doc.FindFrame("transducer")->axes,
            LoadTransducerFixture(kFixtures / "transducers/transducer-sim-linear.json").axes);
  EXPECT_NE(reference_doc.FindFrame("transducer")->axes->origin.find("probe face"), std::string::npos);
  for (const auto& [name, text] : files) {
    std::ofstream(*dir_ / name) << text;
    EXPECT_EQ(LoadCameraModel(*dir_ / name).intrinsics(), lens.intrinsics()) << name;
    const Result r = run(*dir_ / name, "formats-" + name + ".json");
    ASSERT_EQ(r.status, 0) << name << ":\n" << r.output;
    const NamedTransform* t = ReadDocument(*dir_ / ("formats-" + name + ".json")).FindTransform("T_camera_transducerboard");
    ASSERT_TRUE(t);
    // The same camera, images and solver: the same numbers.
    EXPECT_LT(CompareTransforms(t->transform, T).translation_mm, 1e-9) << name;
    EXPECT_LT(CompareTransforms(t->transform, T).rotation_rad, 1e-12) << name;
  }
  const Result bad = run(*dir_ / "good" / "pose-0.png", "formats-bad.json");
  EXPECT_EQ(bad.status, 2) << bad.output;  // an input file error, as for a bad fixture
  EXPECT_NE(bad.output.find((*dir_ / "good" / "pose-0.png").string() + ": <root>: is not UTF-8 text, so not a camera model"),
            std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(*dir_ / "formats-bad.json"));
}

TEST_F(CalMirrorApp, RefusesAnImageWithoutTheMirrorBoard) {
  const fs::path f = Folder("no-mirror-board", 4);
  WriteImage((f / "blank.png").string(), ImageU8(1288, 964, 90));
  const fs::path out = *dir_ / "no-mirror-board.json";
  const Result r = RunApp(ImageArgs(f, out));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("REFUSED blank.png: mirror board not found"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("nothing written"), std::string::npos);
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(CalMirrorApp, RefusesAnImageWithoutTheTransducerBoard) {
  const fs::path f = Folder("no-transducer-board", 4);
  RenderInto(f / "empty-mirror.png", GoodPose(), {.transducer_board = false});
  const fs::path out = *dir_ / "no-transducer-board.json";
  const Result r = RunApp(ImageArgs(f, out));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("REFUSED empty-mirror.png: transducer board not found"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(CalMirrorApp, RefusesAMirrorNearlyParallelToTheImagePlane) {
  const fs::path f = Folder("parallel", 4);
  // Mirror facing the camera squarely (normal 1 deg off the axis), board in view.
  const Eigen::Vector3d z = -Eigen::Vector3d(0.0, 0.0175, 1).normalized();
  const Eigen::Vector3d x = (Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX().dot(z) * z).normalized();
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  RenderInto(f / "parallel.png", RigidTransform(R, Eigen::Vector3d(20, 0, 150)), {});
  const fs::path out = *dir_ / "parallel.json";
  const Result r = RunApp(ImageArgs(f, out));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("REFUSED parallel.png: mirror nearly parallel"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(CalMirrorApp, RefusesTooFewImages) {
  const fs::path out = *dir_ / "few.json";
  const Result r = RunApp(ImageArgs(Folder("few", 2), out));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("need at least 3 usable images, got 2"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out));
}

// A camera-mount prior turned 45 deg about the optical axis sits between
// two labellings of the square transducer board: refused, not guessed.
TEST_F(CalMirrorApp, RefusesATransducerLabellingThePriorCannotResolve) {
  std::ifstream in(kFixtures / "transducers/transducer-sim-linear.json");
  nlohmann::json j = nlohmann::json::parse(in);
  const double c = std::sqrt(0.5);
  j["camera_mount_prior"]["T_transducer_camera"] = {
      {c, -c, 0, -40}, {c, c, 0, -20}, {0, 0, 1, -15}, {0, 0, 0, 1}};
  const fs::path fixture = *dir_ / "turned-prior.json";
  std::ofstream(fixture) << j.dump(2);
  const fs::path out = *dir_ / "turned.json";
  const Result r = RunApp(ImageArgs(Folder("turned", 3), out, fixture.string()));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("labelling prior"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out));
}

// Issue 9: --save-images wrote "mirror-02.png.png"; the saved image keeps
// its name (bench images, named pose-N, get .png). Saving into the images
// folder would overwrite the inputs and is refused.
TEST_F(CalMirrorApp, SavesImagesUnderTheirOwnNames) {
  EXPECT_TRUE(fs::exists(*dir_ / "good/pose-0.png"));  // from the bench run
  EXPECT_FALSE(fs::exists(*dir_ / "good/pose-0.png.png"));
  const fs::path f = Folder("save", 3);
  const fs::path saved = *dir_ / "saved";
  const Result r = RunApp(ImageArgs(f, *dir_ / "save.json") + " --save-images " + saved.string());
  ASSERT_EQ(r.status, 0) << r.output;
  for (int i = 0; i < 3; ++i) {
    const std::string name = "pose-" + std::to_string(i) + ".png";
    EXPECT_TRUE(fs::exists(saved / name)) << name;
    EXPECT_FALSE(fs::exists(saved / (name + ".png"))) << name;
  }
  const Result over = RunApp(ImageArgs(f, *dir_ / "save-over.json") + " --save-images " + f.string());
  EXPECT_EQ(over.status, 2) << over.output;
  EXPECT_NE(over.output.find("would overwrite the input"), std::string::npos) << over.output;
  EXPECT_FALSE(fs::exists(*dir_ / "save-over.json"));
}

// Issue 9: the 5 deg minimum tilt had no override; --min-tilt lowers it, and
// the refusal says it is the total tilt and names the option.
TEST_F(CalMirrorApp, MinTiltOverridesTheNearlyParallelRefusal) {
  const fs::path f = Folder("min-tilt", 3);
  // Normal 3 deg from the optical axis, both boards in view.
  const Eigen::Vector3d z = -Eigen::Vector3d(0.0, std::tan(3 * std::numbers::pi / 180), 1).normalized();
  const Eigen::Vector3d x = (Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX().dot(z) * z).normalized();
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  RenderInto(f / "flat.png", RigidTransform(R, Eigen::Vector3d(20, 0, 150)), {});
  const Result strict = RunApp(ImageArgs(f, *dir_ / "strict.json"));
  EXPECT_EQ(strict.status, 1) << strict.output;
  EXPECT_NE(strict.output.find("REFUSED flat.png: mirror nearly parallel to the image plane (total "
                               "tilt: normal "),
            std::string::npos)
      << strict.output;
  EXPECT_NE(strict.output.find("deg from the optical axis, need >= 5.0 deg)"), std::string::npos)
      << strict.output;
  EXPECT_NE(strict.output.find("--min-tilt"), std::string::npos) << strict.output;
  const Result relaxed = RunApp(ImageArgs(f, *dir_ / "relaxed.json") + " --min-tilt 2 --skip-bad");
  EXPECT_EQ(relaxed.output.find("nearly parallel"), std::string::npos) << relaxed.output;
  const Result range = RunApp(ImageArgs(f, *dir_ / "x.json") + " --min-tilt 60");
  EXPECT_NE(range.status, 0);
  EXPECT_NE(range.output.find("--min-tilt"), std::string::npos) << range.output;
}

// Issue 9: the labelling prior could only come from a transducer fixture.
// Without one the square board cannot be labelled; --board-prior (the
// board's x axis in the camera frame) resolves it and is recorded.
TEST_F(CalMirrorApp, BoardPriorFromTheCommandLineResolvesTheLabelling) {
  std::ifstream in(kFixtures / "transducers/transducer-sim-linear.json");
  nlohmann::json j = nlohmann::json::parse(in);
  j.erase("camera_mount_prior");
  const fs::path fixture = *dir_ / "no-prior.json";
  std::ofstream(fixture) << j.dump(2);
  const fs::path f = Folder("board-prior", 3);
  const Result none = RunApp(ImageArgs(f, *dir_ / "no-prior-out.json", fixture.string()));
  EXPECT_EQ(none.status, 1) << none.output;
  EXPECT_NE(none.output.find("no labelling prior"), std::string::npos) << none.output;
  // The true board x axis in the camera frame, rounded as a user would.
  const Eigen::Vector3d x = truth_.rotation().col(0);
  char arg[64];
  std::snprintf(arg, sizeof arg, "%.1f,%.1f,%.1f", x.x(), x.y(), x.z());
  const fs::path out = *dir_ / "board-prior.json";
  const Result r = RunApp(ImageArgs(f, out, fixture.string()) + " --board-prior " + arg);
  ASSERT_EQ(r.status, 0) << r.output;
  const CalibrationDocument doc = ReadDocument(out);
  EXPECT_EQ(doc.results.at("labelling_prior").at("source"), "--board-prior");
  EXPECT_LT(CompareTransforms(doc.FindTransform("T_camera_transducerboard")->transform, truth_)
                .translation_mm,
            0.2);
  const Result bad = RunApp(ImageArgs(f, *dir_ / "bad-prior.json", fixture.string()) +
                            " --board-prior 1,0");
  EXPECT_EQ(bad.status, 2) << bad.output;
  EXPECT_NE(bad.output.find("--board-prior 1,0: expected"), std::string::npos) << bad.output;
}

// Issue 9: the shipped transducer fixture's mount prior must match the
// shipped bench (it was 5 deg off): every bench image's chosen labelling has
// its x axis within 1 deg of the prior's (PnP noise only).
TEST_F(CalMirrorApp, ShippedPriorMatchesTheShippedBench) {
  const CalibrationDocument doc = ReadDocument(*dir_ / "bench.json");
  const auto& images = doc.results.at("images");
  ASSERT_EQ(images.size(), 10u);
  for (const auto& image : images) {
    EXPECT_LT(image.at("labelling_prior_angle_rad").get<double>(), 1 * std::numbers::pi / 180)
        << image.dump();
  }
}

// Issue 9: one odd image (1x1, not an image at all) aborted the whole run
// with an OpenCV message naming nothing. Each is refused by name; with
// --skip-bad the rest is solved, and provenance lists only the images used.
TEST_F(CalMirrorApp, RefusesOddImagesByNameAndSkipsThem) {
  const fs::path f = Folder("odd", 3);
  WriteImage((f / "tiny.png").string(), ImageU8(1, 1, 128));
  std::ofstream(f / "garbage.png") << "this is not a PNG file";
  const fs::path out = *dir_ / "odd.json";
  const Result r = RunApp(ImageArgs(f, out));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("REFUSED tiny.png:"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("REFUSED garbage.png:"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("[5/5]"), std::string::npos) << r.output;  // the run went on
  EXPECT_FALSE(fs::exists(out));
  const Result skip = RunApp(ImageArgs(f, out) + " --skip-bad");
  ASSERT_EQ(skip.status, 0) << skip.output;
  const CalibrationDocument doc = ReadDocument(out);
  for (const auto& input : doc.provenance.inputs) {
    EXPECT_EQ(input.path.find("garbage"), std::string::npos) << input.path;
  }
  EXPECT_NE(doc.results.at("warnings").dump().find("2 of 5 image(s) refused"), std::string::npos);
}

// Issue 9: "type must be number, but is string" named neither the file nor
// the member.
TEST_F(CalMirrorApp, NamesTheFileAndMemberOfABadBenchValue) {
  std::ifstream in(kFixtures / "benches/mirror-sim.json");
  nlohmann::json j = nlohmann::json::parse(in);
  j["mirror_poses"]["count"] = "10";
  j["mirror_layout"]["reflective_region"][2] = "70";
  const fs::path bench = *dir_ / "bad-bench.json";
  std::ofstream(bench) << j.dump(2);
  const Result r = RunApp("--bench " + bench.string() + " -o " + (*dir_ / "bad-bench-out.json").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(bench.string() + ": /mirror_layout/reflective_region/2: expected a number"),
            std::string::npos)
      << r.output;
  j["mirror_layout"]["reflective_region"][2] = 70;
  std::ofstream(bench) << j.dump(2);
  const Result count = RunApp("--bench " + bench.string() + " -o " + (*dir_ / "bad-bench-out.json").string());
  EXPECT_EQ(count.status, 2) << count.output;
  EXPECT_NE(count.output.find(bench.string() + ": /mirror_poses/count: expected an integer"),
            std::string::npos)
      << count.output;
}

// Issue 9: the guidance named no component ("tilt 8.7 deg ... tilts so far
// -2..-2 deg") and asked "turn further right" to the end of a run that then
// passed. Each image now gives its total and component tilts, the last one
// asks for nothing, and a spread short of the advice is a warning in the
// terminal and in the document (the shipped bench's horizontal range is short).
TEST_F(CalMirrorApp, GuidanceNamesTiltComponentsAndEndsWithAWarning) {
  const std::string& out = *bench_output_;
  EXPECT_NE(out.find("mirror normal"), std::string::npos) << out;
  EXPECT_NE(out.find("deg from the optical axis (horizontal"), std::string::npos) << out;
  const std::size_t last = out.find("[10/10]");
  ASSERT_NE(last, std::string::npos) << out;
  const std::string last_line = out.substr(last, out.find('\n', last) - last);
  EXPECT_EQ(last_line.find("next:"), std::string::npos) << last_line;
  EXPECT_NE(out.find("warning: mirror poses spread less than advised (mirror normal tilt: horizontal"),
            std::string::npos)
      << out;
  const CalibrationDocument doc = ReadDocument(*dir_ / "bench.json");
  ASSERT_EQ(doc.results.at("warnings").size(), 1u) << doc.results.dump();
  EXPECT_NE(doc.results.at("warnings")[0].get<std::string>().find("spread less than advised"),
            std::string::npos);
}

void ExpectReport(const fs::path& report, const fs::path& images) {
  const std::set<std::string> pngs = reporttest::ExpectReportComplete(report);
  for (const char* png : {"scene.png", "result.png", "residuals-all.png", "residuals-rms.png",
                          "residuals-view-0.png", "residuals-view-3.png"}) {
    EXPECT_TRUE(pngs.count(png)) << png;
  }
  EXPECT_EQ(pngs.size(), 8u);
  const std::string html = reporttest::ReadText(report / "index.html");
  for (const char* text : {"Error budget", "mirror board thickness", "camera intrinsics",
                           "T_camera_transducer", "pose-3.png"}) {
    EXPECT_NE(html.find(text), std::string::npos) << text;
  }
  const fs::path again = report.parent_path() / "report-again.json";
  const Result busy = RunApp("--images " + images.string() +
                             " --mirror mirror-back-silvered-2mm --transducer transducer-sim-linear "
                             "--camera " + (report.parent_path() / "camera.json").string() + " -o " +
                             again.string() + " --report " + report.string());
  EXPECT_EQ(busy.status, 2) << busy.output;
  EXPECT_NE(busy.output.find(report.string()), std::string::npos) << busy.output;
  EXPECT_EQ(busy.output.find("[1/4]"), std::string::npos) << busy.output;  // refused before the work
  EXPECT_FALSE(fs::exists(again));
}

double Sigma2(const nlohmann::json& v, int i) { return std::pow(v.at(i).get<double>(), 2); }

// Issue 10: the covariance holds every source: the corner noise, each
// fixture tolerance the shipped fixtures state, and the camera document's
// intrinsics covariance, which adds exactly its own term. Section 3: the
// same run's --report DIR writes the page beside the document (3-D scene,
// the result's ellipsoid, residuals of all views and each view, the
// budget), every link resolving to a drawn PNG; a report folder in use is
// refused before any work.
TEST_F(CalMirrorApp, ErrorBudgetNamesEverySourceAndTheCameraAddsItsTerm) {
  WriteCameraDocument(*dir_ / "camera-cov.json", 0, CameraCovariance());
  const fs::path images = Folder("budget", 4);
  const fs::path plain_out = *dir_ / "budget-plain.json", cov_out = *dir_ / "budget-cov.json";
  const Result plain = RunApp(ImageArgs(images, plain_out));
  ASSERT_EQ(plain.status, 0) << plain.output;
  const Result r = RunApp("--images " + images.string() +
                          " --mirror mirror-back-silvered-2mm --transducer transducer-sim-linear "
                          "--camera " + (*dir_ / "camera-cov.json").string() + " -o " + cov_out.string() +
                          " --report " + (*dir_ / "report").string());
  ASSERT_EQ(r.status, 0) << r.output;
  ExpectReport(*dir_ / "report", images);
  EXPECT_NE(r.output.find("its intrinsics covariance enters the error budget"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("error budget at the probe point"), std::string::npos) << r.output;
  const CalibrationDocument with = ReadDocument(cov_out), without = ReadDocument(plain_out);
  std::vector<std::string> sources;
  nlohmann::json camera_term;
  for (const auto& term : with.results.at("error_budget")) {
    sources.push_back(term.at("source"));
    if (term.at("source") == "camera intrinsics") camera_term = term;
    EXPECT_NE(r.output.find(term.at("source").get<std::string>()), std::string::npos) << term.dump();
  }
  EXPECT_EQ(sources, (std::vector<std::string>{"corner noise", "mirror board square size",
                                               "transducer board square size", "mirror board thickness",
                                               "glass thickness", "refractive index", "camera intrinsics"}));
  EXPECT_EQ(without.results.at("error_budget").size(), 6u);  // no covariance in camera.json
  ASSERT_TRUE(with.cameras.at(0).intrinsics_covariance);
  // Per axis, the variance grows by the camera term's and nothing else.
  const auto& s_with = with.results.at("sigma_translation");
  const auto& s_without = without.results.at("sigma_translation");
  for (int i = 0; i < 3; ++i) {
    const double term = Sigma2(camera_term.at("sigma_translation"), i);
    EXPECT_GT(term, 0);
    EXPECT_NEAR(Sigma2(s_with, i) - Sigma2(s_without, i), term, 1e-6 * Sigma2(s_with, i)) << i;
  }
  // The same images: the result itself does not move.
  EXPECT_LT(CompareTransforms(with.FindTransform("T_camera_transducerboard")->transform,
                              without.FindTransform("T_camera_transducerboard")->transform)
                .translation_mm,
            1e-9);
}

// Issue 10: --bench ignored --camera. The bench renders with its true
// camera; the calibration uses the given model, so the result inherits its
// error, and the same corners solved with the true camera show how much.
TEST_F(CalMirrorApp, BenchHonoursTheGivenCamera) {
  std::ifstream in(kFixtures / "benches/mirror-sim.json");
  nlohmann::json j = nlohmann::json::parse(in);
  j["mirror_poses"]["count"] = 5;  // cheap: 5 renders of 1 sample per pixel
  j["render"]["samples_per_axis"] = 1;
  const fs::path bench = *dir_ / "small-bench.json";
  std::ofstream(bench) << j.dump(2);
  // fx and fy 5 px off, stated as their 1-sigma: the camera error is 1 sigma.
  const fs::path camera = *dir_ / "camera-off.json";
  WriteCameraDocument(camera, 5.0, CameraCovariance(5.0));
  const fs::path out = *dir_ / "bench-camera.json";
  const Result r = RunApp("--bench " + bench.string() + " --camera " + camera.string() + " -o " +
                          out.string() + " --min-images 4");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("solved with the bench's true camera"), std::string::npos) << r.output;
  const CalibrationDocument doc = ReadDocument(out);
  EXPECT_DOUBLE_EQ(doc.cameras.at(0).intrinsics.at(0), NeedlePaperCamera().fx() + 5.0);
  EXPECT_EQ(doc.results.at("camera_source"), camera.string());
  const auto& sim = doc.results.at("simulation");
  const double with = sim.at("translation_error").get<double>();
  const double without = sim.at("with_true_camera").at("translation_error").get<double>();
  // A 5 px focal error (0.3 %) moves the result by ~0.2 mm (measured 0.17);
  // the true camera's result is within ~0.05 mm (1 sample per pixel).
  EXPECT_GT(with, without + 0.1) << sim.dump();
  // The covariance covers the inherited error; without the camera's term it
  // does not.
  EXPECT_LT(std::sqrt(sim.at("mahalanobis2").get<double>()), 4.5) << sim.dump();
  EXPECT_GT(sim.at("mahalanobis2_without_camera").get<double>(), 2 * sim.at("mahalanobis2").get<double>())
      << sim.dump();
  // A model of another camera cannot calibrate this bench's images.
  WriteCameraDocument(*dir_ / "camera-vga.json", 0, std::nullopt, {640, 480});
  const Result vga = RunApp("--bench " + bench.string() + " --camera " +
                            (*dir_ / "camera-vga.json").string() + " -o " + (*dir_ / "vga.json").string());
  EXPECT_EQ(vga.status, 2) << vga.output;
  EXPECT_NE(vga.output.find("is a 640x480 camera; bench mirror-sim renders 1288x964"), std::string::npos)
      << vga.output;
  EXPECT_FALSE(fs::exists(*dir_ / "vga.json"));
}

}  // namespace
}  // namespace calbench
