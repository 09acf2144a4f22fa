// Render time of the simulated twin: the needle paper's 1288x964 camera,
// 4x4 supersampling, a 10x7-inner-corner 30 mm chessboard filling much of
// the view. The one-off ray-lattice unprojection is timed separately.
#include <benchmark/benchmark.h>

#include "libcal/camera/lens_model.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench {
namespace {

Scene NeedleBoardScene() {
  const ChessboardPattern board{10, 7, 30.0, 30.0};
  // Board centre (135, 90) at 560 mm, slightly tilted: ~80 % of the width.
  const Eigen::Matrix3d R = ExpSO3({0.15, -0.2, 0.05});
  Scene scene;
  scene.AddTarget(board, RigidTransform(R, Eigen::Vector3d(0, 0, 560) - R * Eigen::Vector3d(135, 90, 0)));
  return scene;
}

void BM_RenderIrradiance(benchmark::State& state) {
  RenderOptions o;
  o.samples_per_axis = int(state.range(0));
  SimulatedCamera cam("bench", NeedlePaperCamera(), o);
  cam.SetScene(NeedleBoardScene());
  cam.PrepareRays();  // excluded: the one-off cost, see BM_PrepareRays
  for (auto _ : state) benchmark::DoNotOptimize(cam.RenderIrradiance());
  state.counters["Mrays/s"] = benchmark::Counter(
      double(state.iterations()) * 1288 * 964 * o.samples_per_axis * o.samples_per_axis / 1e6,
      benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderIrradiance)->Arg(4)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RenderWithEdgeRefinement(benchmark::State& state) {
  RenderOptions o;
  o.edge_samples_per_axis = 16;
  SimulatedCamera cam("bench", NeedlePaperCamera(), o);
  cam.SetScene(NeedleBoardScene());
  cam.PrepareRays();
  for (auto _ : state) benchmark::DoNotOptimize(cam.RenderIrradiance());
}
BENCHMARK(BM_RenderWithEdgeRefinement)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ApplySensor(benchmark::State& state) {
  SimulatedCamera cam("bench", NeedlePaperCamera());
  cam.SetScene(NeedleBoardScene());
  const ImageF32 irradiance = cam.RenderIrradiance();
  std::uint64_t seed = 0;
  for (auto _ : state) benchmark::DoNotOptimize(cam.ApplySensor(irradiance, seed++));
}
BENCHMARK(BM_ApplySensor)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_PrepareRays(benchmark::State& state) {
  for (auto _ : state) {
    // A fresh step each time defeats the process-wide lattice share.
    RenderOptions o;
    o.ray_lattice_step_px = 1.0 + 1e-9 * double(state.iterations());
    SimulatedCamera cam("bench", NeedlePaperCamera(), o);
    cam.PrepareRays();
  }
}
BENCHMARK(BM_PrepareRays)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);

}  // namespace
}  // namespace calbench
