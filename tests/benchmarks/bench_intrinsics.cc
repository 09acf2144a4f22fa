// Intrinsics benchmarks: detection per frame (chessboard, AprilGrid) at
// 640 x 480 and 1288 x 964 on ray-traced views, the mrcal solve of 25
// views, and the same corners.vnl through mrcal-calibrate-cameras (run as
// a process, so its time includes Python start-up).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include "libcal/camera/saddle_refinement.h"
#include "libcal/intrinsics/corners_vnl.h"
#include "libcal/intrinsics/mrcal_solver.h"
#include "rigs/camera/pose_generator.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench {
namespace {

// The needle paper's camera, or the same optics on a 640 x 480 imager
// (scaled focal length and centre).
LensModel Camera(int width) {
  const LensModel full = NeedlePaperCamera();
  if (width == full.imager().width) return full;
  std::vector<double> k = full.intrinsics();
  const double s = double(width) / full.imager().width;
  for (int i = 0; i < 4; ++i) k[std::size_t(i)] *= s;
  return LensModel(full.name(), k, {width, int(std::lround(full.imager().height * s))});
}

AprilGridPattern Grid() { return AprilGridPattern{}; }

ImageU8 View(int width, const TargetPattern& pattern) {
  SimulatedCamera cam("bench", Camera(width));
  PoseGeneratorOptions o;
  o.num_poses = 1;
  o.view_from_plus_z = std::holds_alternative<AprilGridPattern>(pattern);
  Scene scene;
  scene.AddTarget(pattern, GeneratePoses(cam.model(), pattern, o).front());
  cam.SetScene(scene);
  return cam.ApplySensor(cam.RenderIrradiance(), 1);
}

void BM_DetectChessboard(benchmark::State& state) {
  const ImageU8 image = View(int(state.range(0)), ChessboardPattern{10, 7, 30, 30});
  for (auto _ : state) benchmark::DoNotOptimize(DetectChessboard(image, {10, 7, 30}));
}
BENCHMARK(BM_DetectChessboard)->Arg(640)->Arg(1288)->Unit(benchmark::kMillisecond);

void BM_DetectChessboardQuickLocator(benchmark::State& state) {
  const ImageU8 image = View(int(state.range(0)), ChessboardPattern{10, 7, 30, 30});
  for (auto _ : state) benchmark::DoNotOptimize(DetectChessboard(image, {10, 7, 30}, {.quick_locator = true}));
}
BENCHMARK(BM_DetectChessboardQuickLocator)->Arg(640)->Arg(1288)->Unit(benchmark::kMillisecond);

// The symmetric refinement alone (part of both detections above).
void BM_RefineChessboardSaddles(benchmark::State& state) {
  const ImageU8 image = View(int(state.range(0)), ChessboardPattern{10, 7, 30, 30});
  const auto start = DetectChessboard(image, {10, 7, 30});
  for (auto _ : state) {
    std::vector<Eigen::Vector2d> corners = start->pixels;
    benchmark::DoNotOptimize(RefineChessboardSaddles(image, 10, 7, &corners));
  }
}
BENCHMARK(BM_RefineChessboardSaddles)->Arg(640)->Arg(1288)->Unit(benchmark::kMillisecond);

void BM_DetectAprilGrid(benchmark::State& state) {
  const ImageU8 image = View(int(state.range(0)), Grid());
  for (auto _ : state) benchmark::DoNotOptimize(DetectAprilGrid(image, {6, 6, 30, 0.3, 0}));
}
BENCHMARK(BM_DetectAprilGrid)->Arg(640)->Arg(1288)->Unit(benchmark::kMillisecond);

// 25 views of the 10 x 7 board: exact projections + 0.1 px Gaussian noise.
IntrinsicsProblem Synthetic25() {
  const LensModel cam = NeedlePaperCamera();
  const ChessboardPattern board{10, 7, 30, 30};
  PoseGeneratorOptions o;
  o.num_poses = 25;
  o.seed = 3;
  IntrinsicsProblem p{MakeTarget(ChessboardSpec{10, 7, 30}), cam.imager(), {}};
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.1);
  int v = 0;
  for (const RigidTransform& T : GeneratePoses(cam, board, o)) {
    BoardDetection d;
    d.imager = cam.imager();
    for (const Eigen::Vector3d& X : p.target.points) {
      d.pixels.push_back(cam.Project(T * X) + Eigen::Vector2d(noise(rng), noise(rng)));
      d.weights.push_back(1);
    }
    p.views.push_back({"view" + std::to_string(v++) + ".png", d});
  }
  return p;
}

void BM_SolveMrcal25Views(benchmark::State& state) {
  const IntrinsicsProblem p = Synthetic25();
  IntrinsicsOptions o;
  o.focal_seed_px = 1600;
  for (auto _ : state) benchmark::DoNotOptimize(SolveIntrinsicsMrcal(p, o));
}
BENCHMARK(BM_SolveMrcal25Views)->Unit(benchmark::kMillisecond);

void BM_MrcalCalibrateCameras25Views(benchmark::State& state) {
  const IntrinsicsProblem p = Synthetic25();
  const auto dir = std::filesystem::temp_directory_path() / "calbench_bench_intrinsics";
  std::filesystem::create_directories(dir / "out");
  std::vector<CornersVnlView> views;
  for (const auto& v : p.views) views.push_back({v.name, v.detection});
  {
    std::ofstream out(dir / "corners.vnl");
    WriteCornersVnl(out, views, 70);
  }
  const std::string cmd = "mrcal-calibrate-cameras --corners-cache " + (dir / "corners.vnl").string() +
                          " --lensmodel LENSMODEL_OPENCV5 --focal 1600 --object-spacing 30"
                          " --object-width-n 10 --object-height-n 7 --imagersize 1288 964"
                          " --outdir " + (dir / "out").string() + " '*.png' > /dev/null 2>&1";
  for (auto _ : state) {
    if (std::system(cmd.c_str()) != 0) state.SkipWithError("mrcal-calibrate-cameras failed");
  }
}
BENCHMARK(BM_MrcalCalibrateCameras25Views)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
}  // namespace calbench
