// cal-intrinsics as a process: outputs, skipped inputs and refusals.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "libcal/camera/opencv_api.h"
#include "libcal/intrinsics/corners_vnl.h"
#include "tests/apps/cal-intrinsics/run_app.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
const std::string kReal = CALBENCH_REAL_DATA_DIR "/opencv-stereo-right";
using Result = apptest::AppResult;
using apptest::RunApp;

fs::path Fresh(const std::string& name) { return apptest::FreshDir("cal_intrinsics_app", name); }

using apptest::Slurp;

TEST(CalIntrinsicsApp, ImagesWithBadInputsAndExports) {
  const fs::path d = Fresh("images");
  for (const auto& e : fs::directory_iterator(kReal))
    if (e.path().extension() == ".jpg") fs::copy_file(e.path(), d / e.path().filename());
  std::ofstream(d / "broken.jpg") << "not an image";
  WriteImage((d / "blank.png").string(), ImageU8(640, 480, 128));
  const Result r = RunApp("--target chessboard-9x6-25mm --images '" + (d / "*.jpg").string() + "' " +
                           (d / "blank.png").string() + " -o " + (d / "cam.json").string() +
                           " --cameramodel " + (d / "cam.cameramodel").string() +
                           " --opencv-yaml " + (d / "cv.yaml").string() + " --ros-yaml " +
                           (d / "ros.yaml").string(),
                       d);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("broken.jpg: SKIPPED"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("blank.png: target NOT FOUND"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("RMS reprojection error"), std::string::npos);
  EXPECT_NE(r.output.find("+-"), std::string::npos);
  EXPECT_NE(r.output.find("projection uncertainty"), std::string::npos);
  const std::string doc = Slurp(d / "cam.json");
  EXPECT_NE(doc.find("camera-intrinsics"), std::string::npos);
  EXPECT_NE(doc.find("LENSMODEL_OPENCV5"), std::string::npos);
  EXPECT_NE(Slurp(d / "cam.cameramodel").find("LENSMODEL_OPENCV5"), std::string::npos);
  const std::string cv = Slurp(d / "cv.yaml");
  for (const char* key : {"camera_matrix", "distortion_coefficients", "image_width",
                          "image_height", "avg_reprojection_error"}) {
    EXPECT_NE(cv.find(key), std::string::npos) << key;
  }
  EXPECT_NE(Slurp(d / "ros.yaml").find("distortion_model: plumb_bob"), std::string::npos);

  // Same output again: refused without --force, nothing changed.
  const Result again = RunApp("--target chessboard-9x6-25mm --images " + (d / "right01.jpg").string() +
                               " -o " + (d / "cam.json").string(), d);
  EXPECT_NE(again.status, 0);
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  EXPECT_EQ(Slurp(d / "cam.json"), doc);
}

TEST(CalIntrinsicsApp, FewerThanThreeViewsIsAnError) {
  const fs::path d = Fresh("two");
  const Result r = RunApp("--target chessboard-9x6-25mm --images " + kReal + "/right01.jpg " + kReal +
                           "/right02.jpg -o " + (d / "cam.json").string(), d);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("need at least 3"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "cam.json"));
}

// Views of a board at one orientation, translated only: the focal length
// is unobservable.
TEST(CalIntrinsicsApp, ParallelViewsAreAnError) {
  const fs::path d = Fresh("parallel");
  const LensModel cam = NeedlePaperCamera();
  std::vector<CornersVnlView> views;
  for (int v = 0; v < 6; ++v) {
    BoardDetection det;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 9; ++c) {
        const Eigen::Vector3d p(c * 25.0 - 100 + 30 * (v % 3), r * 25.0 - 60 + 20 * (v / 3), 800 + 40 * v);
        det.pixels.push_back(cam.Project(p));
        det.weights.push_back(1);
      }
    views.push_back({"v" + std::to_string(v) + ".png", det});
  }
  {
    std::ofstream out(d / "corners.vnl");
    WriteCornersVnl(out, views, 54);
  }
  const Result r = RunApp("--object-width-n 9 --object-height-n 6 --object-spacing 25 --corners " +
                           (d / "corners.vnl").string() + " --imagersize 1288 964 -o " +
                           (d / "cam.json").string(), d);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("parallel"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "cam.json"));
}

TEST(CalIntrinsicsApp, MalformedCornersLineIsNamed) {
  const fs::path d = Fresh("malformed");
  std::ofstream(d / "corners.vnl") << "# filename x y level\na.png 1 2 0\na.png 1 2 0\n"
                                      "a.png 1 2 0\na.png one 2 0\n";
  const Result r = RunApp("--object-width-n 2 --object-height-n 2 --object-spacing 25 --corners " +
                           (d / "corners.vnl").string() + " --imagersize 640 480 -o " +
                           (d / "cam.json").string(), d);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("corners.vnl:5:"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "cam.json"));
}

}  // namespace
}  // namespace calbench
