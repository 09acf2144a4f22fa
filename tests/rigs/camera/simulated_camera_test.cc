// The twin against ground truth: calbench's chessboard detector (OpenCV's
// corners refined by point symmetry) on rendered images must land on the
// twin's true corner projections, for a mild, a strongly distorted and a
// splined lens.
//
// OpenCV's findChessboardCornersSB alone is off by 0.02-0.1 px on the same
// images (biased on tilted boards and under a brightness gradient), which
// is what limited this check before the symmetric refinement. What is left
// (0.008-0.016 px) is mostly the render's 4 x 4 supersampling of edges
// that run along pixel rows or columns (saddle_refinement_test.cc).
#include "rigs/camera/simulated_camera.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include "libcal/camera/detection.h"
#include "libcal/camera/opencv_api.h"
#include "tests/rigs/camera/test_util.h"

namespace calbench {
namespace {

using test::Deg;

const ChessboardPattern kBoard{10, 7, 30.0, 30.0};

LensModel Opencv8Camera() {
  return LensModel("LENSMODEL_OPENCV8",
                   {800, 800, 639.5, 479.5, -0.3, 0.1, 0.001, -0.0005, -0.01, 0.05, 0.01, 0.0},
                   {1280, 960});
}

// Pure stereographic plus a smooth perturbation of the spline deltas.
LensModel SplinedCamera() {
  const int nx = 12, ny = 9;
  const std::string name = "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=" + std::to_string(nx) +
                           "_Ny=" + std::to_string(ny) + "_fov_x_deg=120";
  std::vector<double> in = {600, 600, 639.5, 479.5};
  for (int iy = 0; iy < ny; ++iy) {
    for (int ix = 0; ix < nx; ++ix) {
      const double u = double(ix) / (nx - 1), v = double(iy) / (ny - 1);
      in.push_back(0.004 * std::sin(3.14159 * u) * std::cos(2.0 * v));
      in.push_back(-0.003 * std::cos(2.5 * u) * std::sin(3.14159 * v));
    }
  }
  return LensModel(name, in, {1280, 960});
}

// Wide-angle lenses are built to vignette far less than cos^4 (which would
// leave the field edge at 1/4 brightness); the brightness gradient across a
// corner also biases findChessboardCornersSB by several 0.01 px.
RenderOptions WideAngleOptions() {
  RenderOptions o;
  o.vignetting_cos_power = 1;
  return o;
}

struct Result {
  double rms = 0;
  bool found = false;
};

Result DetectAndCompare(const LensModel& lens, const RigidTransform& T_camera_board,
                        const RenderOptions& options, double* seconds = nullptr) {
  SimulatedCamera cam("twin", lens, options);
  Scene scene;
  scene.AddTarget(kBoard, T_camera_board);
  cam.SetScene(scene);
  const auto t0 = std::chrono::steady_clock::now();
  const ImageF32 irradiance = cam.RenderIrradiance();
  if (seconds) *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const ImageU8 image = cam.ApplySensor(irradiance, 7);
  const TrueCornerViews truth = cam.TrueCorners(0);
  for (const CornerView& v : truth.direct) EXPECT_TRUE(v.visible);
  const auto found = DetectChessboard(image, {kBoard.inner_cols, kBoard.inner_rows, kBoard.square_mm});
  if (!found) return {};
  return {test::OrderedRms(found->pixels, test::Pixels(truth.direct)), true};
}

TEST(SimulatedCamera, NeedlePaperCameraCornersWithinTwoHundredthsOfAPixel) {
  const RigidTransform T = test::BoardPose(kBoard, {20, 10, 620}, Deg(15), Deg(-20), Deg(5));
  double seconds = 0;
  const Result r = DetectAndCompare(NeedlePaperCamera(), T, {}, &seconds);
  ASSERT_TRUE(r.found);
  RecordProperty("render_s", std::to_string(seconds));
  std::printf("needle camera: rms %.4f px, render %.3f s\n", r.rms, seconds);
  EXPECT_LT(r.rms, 0.02);
}

TEST(SimulatedCamera, StronglyDistortedOpencv8CornersWithinTwoHundredthsOfAPixel) {
  // Off-centre so the board reaches the strongly distorted field.
  const RigidTransform T = test::BoardPose(kBoard, {-60, 40, 450}, Deg(-10), Deg(15), Deg(-8));
  const Result r = DetectAndCompare(Opencv8Camera(), T, WideAngleOptions());
  ASSERT_TRUE(r.found);
  std::printf("opencv8 camera: rms %.4f px\n", r.rms);
  EXPECT_LT(r.rms, 0.02);
}

TEST(SimulatedCamera, SplinedStereographicCornersWithinTwoHundredthsOfAPixel) {
  const RigidTransform T = test::BoardPose(kBoard, {50, -30, 420}, Deg(25), Deg(15), Deg(10));
  const Result r = DetectAndCompare(SplinedCamera(), T, WideAngleOptions());
  ASSERT_TRUE(r.found);
  std::printf("splined camera: rms %.4f px\n", r.rms);
  EXPECT_LT(r.rms, 0.02);
}

}  // namespace
}  // namespace calbench
