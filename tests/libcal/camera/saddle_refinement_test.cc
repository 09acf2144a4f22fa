// Symmetric saddle refinement scored against the ray-traced twin: the
// needle paper's camera (1288 x 964, OPENCV5, cos^4 vignetting, Gaussian
// blur 0.6 px, 4 x 4 supersampling) viewing the 10 x 7 30 mm chessboard at
// the pose generator's strong tilts (up to 45 deg) over the whole image.
#include "libcal/camera/saddle_refinement.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "libcal/camera/detection.h"
#include "libcal/camera/opencv_api.h"
#include "libcal/geometry/homography.h"
#include "rigs/camera/pose_generator.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench {
namespace {

constexpr int kCols = 10, kRows = 7;

struct View {
  ImageF32 irradiance;
  std::vector<Eigen::Vector2d> truth;  // OpenCV's corner order
};

const std::vector<View>& Views() {
  static const std::vector<View> views = [] {
    const ChessboardPattern board{kCols, kRows, 30, 30};
    SimulatedCamera cam("sim", NeedlePaperCamera());
    PoseGeneratorOptions o;
    o.num_poses = 6;
    o.seed = 7;
    std::vector<View> out;
    for (const RigidTransform& T : GeneratePoses(cam.model(), board, o)) {
      Scene scene;
      scene.AddTarget(board, T);
      cam.SetScene(scene);
      View v{cam.RenderIrradiance(), {}};
      for (const CornerView& c : cam.TrueCorners(0).direct) v.truth.push_back(c.pixel);
      out.push_back(std::move(v));
    }
    return out;
  }();
  return views;
}

// Detected corners may come in either of the two orders of a symmetric
// board; this returns the truth in the detection's order.
std::vector<Eigen::Vector2d> TruthInDetectedOrder(const std::vector<Eigen::Vector2d>& truth,
                                                  const std::vector<Eigen::Vector2d>& found) {
  if ((found.front() - truth.front()).norm() < (found.front() - truth.back()).norm()) return truth;
  return {truth.rbegin(), truth.rend()};
}

struct ErrorStats {
  double rms = 0;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  double worst = 0;
};

ErrorStats Errors(const std::vector<Eigen::Vector2d>& found, const std::vector<Eigen::Vector2d>& truth) {
  ErrorStats s;
  for (std::size_t i = 0; i < found.size(); ++i) {
    const Eigen::Vector2d e = found[i] - truth[i];
    s.rms += e.squaredNorm();
    s.mean += e;
    s.worst = std::max(s.worst, e.norm());
  }
  s.rms = std::sqrt(s.rms / double(found.size()));
  s.mean /= double(found.size());
  return s;
}

struct Scores {
  ErrorStats start, refined, subpix;
};

Scores Score(const View& v, const ImageU8& image) {
  const auto start = FindChessboardCorners(image, kCols, kRows);
  EXPECT_TRUE(start);
  if (!start) return {};
  const auto truth = TruthInDetectedOrder(v.truth, *start);
  std::vector<Eigen::Vector2d> refined = *start, subpix = *start;
  const SaddleRefinementStats stats = RefineChessboardSaddles(image, kCols, kRows, &refined);
  EXPECT_EQ(stats.refined, kCols * kRows);
  RefineCorners(image, 5, &subpix);
  return {Errors(*start, truth), Errors(refined, truth), Errors(subpix, truth)};
}

// Noise-free images show the method's own (systematic) error, together
// with the renderer's: its 4 x 4 supersampling quantises the coverage of
// an edge that runs along a pixel column, the same along the whole edge
// (measured: with 16 x 16 edge resampling the worst view drops from 0.016
// to 0.011 px RMS). Bounded at 0.02 px RMS and 0.06 px worst; OpenCV's
// corners on the same images are 0.05-0.18 px RMS.
TEST(RefineChessboardSaddles, NoiseFreeCornersAreExactToTwoHundredthsOfAPixel) {
  SimulatedCamera cam("sim", NeedlePaperCamera());
  RenderOptions noise_free = cam.options();
  noise_free.read_noise_sigma = 0;
  cam.SetOptions(noise_free);
  for (std::size_t v = 0; v < Views().size(); ++v) {
    const Scores s = Score(Views()[v], cam.ApplySensor(Views()[v].irradiance, 1));
    std::printf("view %zu noise-free: start %.4f, symmetric %.4f (mean %+.4f %+.4f, worst %.4f), "
                "cornerSubPix %.4f px RMS\n",
                v, s.start.rms, s.refined.rms, s.refined.mean.x(), s.refined.mean.y(),
                s.refined.worst, s.subpix.rms);
    EXPECT_LT(s.refined.rms, 0.02) << "view " << v;
    EXPECT_LT(s.refined.worst, 0.06) << "view " << v;
    EXPECT_LT(s.refined.rms, s.start.rms / 3) << "view " << v;
  }
}

// With sensor noise (sigma = 2 grey levels, ~1 % of the contrast) the
// error grows by the noise's share, ~0.005 px: unbiased (mean over a view's
// 70 corners within 0.01 px) and below 0.025 px RMS.
TEST(RefineChessboardSaddles, NoisyCornersAreUnbiasedAndNoiseLimited) {
  SimulatedCamera cam("sim", NeedlePaperCamera());
  for (std::size_t v = 0; v < Views().size(); ++v) {
    const Scores s = Score(Views()[v], cam.ApplySensor(Views()[v].irradiance, 100 + v));
    std::printf("view %zu sigma 2: start %.4f, symmetric %.4f (mean %+.4f %+.4f, worst %.4f), "
                "cornerSubPix %.4f px RMS\n",
                v, s.start.rms, s.refined.rms, s.refined.mean.x(), s.refined.mean.y(),
                s.refined.worst, s.subpix.rms);
    EXPECT_LT(s.refined.rms, 0.025) << "view " << v;
    EXPECT_LT(s.refined.mean.norm(), 0.01) << "view " << v;
  }
}

Eigen::Matrix3d SquaresOf(double square_px, const Eigen::Vector2d& corner) {
  Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
  H.topLeftCorner<2, 2>() *= square_px;
  H.topRightCorner<2, 1>() = corner;
  return H;
}

TEST(RefineSaddle, RefusesWindowsOffTheImageAndImagesWithoutASaddle) {
  ImageU8 flat(100, 100, 128);
  EXPECT_FALSE(RefineSaddle(flat, SquaresOf(20, {50, 50})));
  // A saddle whose window runs off the image.
  ImageU8 board(100, 100, 200);
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x)
      if ((x < 4) != (y < 50)) board.at(x, y) = 20;
  EXPECT_FALSE(RefineSaddle(board, SquaresOf(20, {3.5, 49.5})));
}

// Fraction of pixel [i - 1/2, i + 1/2] beyond an edge at e, after a
// Gaussian blur of sigma: the blurred step averaged over the pixel.
double PixelCoverage(int i, double e, double sigma) {
  double sum = 0;
  for (int k = 0; k < 16; ++k) sum += 0.5 * std::erfc(-(i - 0.5 + (k + 0.5) / 16 - e) / (std::sqrt(2.0) * sigma));
  return sum / 16;
}

TEST(RefineSaddle, FindsAnExactSaddleFromAPixelAway) {
  // Axis-aligned saddle at (50.25, 49.6), blurred by 0.7 px: black where
  // (x - 50.25) (y - 49.6) < 0. A separable blur of the saddle is exactly
  // px py + (1 - px)(1 - py) in the per-axis coverages.
  ImageU8 board(100, 100);
  const double cx = 50.25, cy = 49.6;
  for (int y = 0; y < 100; ++y) {
    for (int x = 0; x < 100; ++x) {
      const double px = PixelCoverage(x, cx, 0.7), py = PixelCoverage(y, cy, 0.7);
      board.at(x, y) = std::uint8_t(std::lround(20 + 180 * (px * py + (1 - px) * (1 - py))));
    }
  }
  const auto q = RefineSaddle(board, SquaresOf(20, {49.4, 50.5}));
  ASSERT_TRUE(q);
  // 8-bit quantisation of the edge pixels alone limits this to ~0.003 px.
  EXPECT_NEAR(q->x(), cx, 0.005);
  EXPECT_NEAR(q->y(), cy, 0.005);
}

}  // namespace
}  // namespace calbench
