// cal-mirror end to end: image folders in, documents out, and every bad
// input refused with a per-image message, a non-zero exit and no file.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "apps/cal-mirror/inputs.h"
#include "apps/cal-mirror/render.h"
#include "libcal/camera/opencv_api.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/provenance.h"
#include "libcal/mirror/refinement.h"
#include "libcal/mirror/simulation.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;

const fs::path kFixtures = CALBENCH_FIXTURES_DIR;
const fs::path kApp = fs::path(CALBENCH_BINARY_DIR) / "apps/cal-mirror/cal-mirror";

struct Result {
  int code = 0;
  std::string output;
};

Result RunApp(const std::string& args) {
  const std::string cmd = kApp.string() + " " + args + " 2>&1";
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(cmd.c_str(), "r"), pclose);
  Result r;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), int(buf.size()), pipe.get())) r.output += buf.data();
  const int status = pclose(pipe.release());
  r.code = WEXITSTATUS(status);
  return r;
}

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
    ASSERT_EQ(r.code, 0) << r.output;
    BuildRig();
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete rig_;
  }

  static void WriteCameraDocument() {
    const LensModel lens = NeedlePaperCamera();
    CalibrationDocument doc;
    doc.kind = DocumentKind::kCameraIntrinsics;
    doc.frames = {{"camera", "test camera"}};
    doc.cameras.push_back({"camera", "camera", lens.name(), lens.intrinsics(),
                           {lens.imager().width, lens.imager().height}, std::nullopt, 0.1});
    ProvenanceRequest req;
    req.tool = "cal-mirror-test";
    doc.provenance = MakeProvenance(req);
    WriteDocument(*dir_ / "camera.json", doc);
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
  static MirrorRig* rig_;
  static RigidTransform truth_, T_transducer_board_;
};

fs::path* CalMirrorApp::dir_ = nullptr;
MirrorRig* CalMirrorApp::rig_ = nullptr;
RigidTransform CalMirrorApp::truth_, CalMirrorApp::T_transducer_board_;

TEST_F(CalMirrorApp, CalibratesFromAnImageFolderAndRefusesToOverwrite) {
  const fs::path out = *dir_ / "images.json";
  const Result r = RunApp(ImageArgs(*dir_ / "good", out));
  ASSERT_EQ(r.code, 0) << r.output;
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
  EXPECT_EQ(again.code, 1);
  EXPECT_NE(again.output.find("exists"), std::string::npos) << again.output;
}

TEST_F(CalMirrorApp, RefusesAnImageWithoutTheMirrorBoard) {
  const fs::path f = Folder("no-mirror-board", 4);
  WriteImage((f / "blank.png").string(), ImageU8(1288, 964, 90));
  const fs::path out = *dir_ / "no-mirror-board.json";
  const Result r = RunApp(ImageArgs(f, out));
  EXPECT_EQ(r.code, 1) << r.output;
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
  EXPECT_EQ(r.code, 1) << r.output;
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
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("REFUSED parallel.png: mirror nearly parallel"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(CalMirrorApp, RefusesTooFewImages) {
  const fs::path out = *dir_ / "few.json";
  const Result r = RunApp(ImageArgs(Folder("few", 2), out));
  EXPECT_EQ(r.code, 1) << r.output;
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
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("mounting prior"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace calbench
