// The marker tracker's image processing per full-size volume (the x4
// probe's 128 x 48 x 160 voxels of 0.301 x 0.386 x 0.314 mm): shaft
// segmentation (libcal/marker/shaft_segmentation.h) and ridge detection with
// the theta/t solve (ridge_detection.h), on a first volume (whole volume
// searched) and while tracking (search limited by the predicted pose).
// Goal: >= 20 volumes/s on one core (the probe's rate; the paper's Matlab
// ran 3/s).
#include <benchmark/benchmark.h>

#include <string>

#include "libcal/marker/ridge_detection.h"
#include "tests/libcal/marker/synthetic_shaft_volume.h"

namespace calbench {
namespace {

struct Scene {
  testing::SyntheticShaft shaft;
  Volume volume;
};

Scene MakeScene(const PoseSolver& solver) {
  Scene scene;
  scene.shaft.direction = {1, 0.05, 0.3};
  scene.shaft.point = {0, 0, 30};
  const std::array<int, 3> size{128, 48, 160};
  const Volume grid = Volume::Zeros(size, {0.301, 0.386, 0.314},
                                    {-0.5 * (size[0] - 1) * 0.301, -0.5 * (size[1] - 1) * 0.386, 8});
  const RigidTransform T_im_A = *ShaftFrameA(grid, scene.shaft.apex, scene.shaft.point, scene.shaft.direction);
  const double origin_s = (T_im_A.translation() - scene.shaft.point).dot(scene.shaft.direction.normalized());
  const Eigen::VectorXd f = solver.shape().Value(1.0);
  for (int i = 0; i < f.size(); ++i) scene.shaft.ridge_s.push_back(f[i] - f.minCoeff() + 12 + origin_s);
  scene.volume = testing::MakeShaftVolume(scene.shaft, size);
  return scene;
}

void BM_MarkerTracking(benchmark::State& state, bool tracking) {
  const PoseSolver solver(ReadMarkerShapeFile(std::string(CALBENCH_FIXTURES_DIR) + "/markers/stoll2012-example2.json"));
  const Scene scene = MakeScene(solver);
  ShaftSegmentationOptions seg_options;
  seg_options.tip_direction = scene.shaft.direction;
  RidgeDetectionOptions options;
  options.surface_radius_mm = scene.shaft.radius;
  // The first volume's answer is the tracker's prediction for the next.
  const ShaftSegmentation first = SegmentShaft(scene.volume, seg_options);
  if (!first.ok()) {
    state.SkipWithError(first.reason.c_str());
    return;
  }
  const RidgeDetection first_det = DetectRidges(scene.volume, first.frame, solver, options);
  if (!first_det.ok()) {
    state.SkipWithError(first_det.reason.c_str());
    return;
  }
  ShaftSearchRegion region{Line3{first_det.frame.origin(), first_det.frame.z_axis()}, 6};
  RidgePrediction prediction{first_det.l, 1.5, 4};
  for (auto _ : state) {
    const ShaftSegmentation seg = SegmentShaft(scene.volume, seg_options, tracking ? &region : nullptr);
    const RidgeDetection det = DetectRidges(scene.volume, seg.frame, solver, options, tracking ? &prediction : nullptr);
    benchmark::DoNotOptimize(det.pose.theta);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["volumes/s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK_CAPTURE(BM_MarkerTracking, first_volume, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_MarkerTracking, tracking, true)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace calbench
