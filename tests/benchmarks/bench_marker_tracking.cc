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
#include "rigs/ultrasound/volume_twin.h"

namespace calbench {
namespace {

// A full-size twin volume: the paper's probe and instrument, the shaft at
// 25 mm depth pitched 15 deg, coming in from -x.
rigs::SimulatedVolume RenderScene(const rigs::VolumeTwin& twin) {
  const Eigen::Vector3d p(-4, 0.4, 25), z = Eigen::Vector3d(1, 0, 0.27).normalized();
  const Eigen::Vector3d y = (-p - z * z.dot(-p)).normalized();
  Eigen::Matrix3d R;
  R << y.cross(z), y, z;
  return twin.Render(RigidTransform(R, p) * MarkerTransformInA(2.9, 0), 0);
}

void BM_MarkerTracking(benchmark::State& state, bool tracking) {
  const std::string fixtures = CALBENCH_FIXTURES_DIR;
  const rigs::VolumeTwin twin(rigs::ReadVolumeProbeFile(fixtures + "/transducers/x4-volume.json"),
                              rigs::MarkedInstrument{ReadMarkerShapeFile(fixtures + "/markers/stoll2012-example2.json")});
  const PoseSolver solver(twin.instrument().shape);
  const rigs::SimulatedVolume shot = RenderScene(twin);
  ShaftSegmentationOptions seg_options;
  seg_options.apex = twin.probe().apex_im;
  seg_options.tip_direction = Eigen::Vector3d::UnitX();
  RidgeDetectionOptions options;
  options.surface_radius_mm = twin.instrument().shaft_radius_mm;
  // The first volume's answer is the tracker's prediction for the next.
  const ShaftSegmentation first = SegmentShaft(shot.volume, seg_options);
  if (!first.ok()) {
    state.SkipWithError(first.reason.c_str());
    return;
  }
  const RidgeDetection first_det = DetectRidges(shot.volume, first.frame, solver, options);
  if (!first_det.ok()) {
    state.SkipWithError(first_det.reason.c_str());
    return;
  }
  const ShaftSearchRegion region{Line3{first_det.frame.origin(), first_det.frame.z_axis()}, 6};
  const RidgePrediction prediction{first_det.l, 1.5, 4};
  for (auto _ : state) {
    const ShaftSegmentation seg = SegmentShaft(shot.volume, seg_options, tracking ? &region : nullptr);
    const RidgeDetection det = DetectRidges(shot.volume, seg.frame, solver, options, tracking ? &prediction : nullptr);
    benchmark::DoNotOptimize(det.pose.theta);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["volumes/s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  // The answer against the truth, for the record.
  const RigidTransform T_im_M = first_det.frame.T_im_A * MarkerTransformInA(first_det.pose.theta, first_det.pose.t);
  state.counters["position_error_mm"] = (T_im_M.translation() - shot.truth.T_im_M.translation()).norm();
  state.counters["theta_error_rad"] = std::abs(AngleDifference(first_det.pose.theta, shot.truth.theta));
}

BENCHMARK_CAPTURE(BM_MarkerTracking, first_volume, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_MarkerTracking, tracking, true)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace calbench
