// Render time of the 3-D volume twin at the paper's settings: the full
// Philips x4 grid (128 x 48 x 160 voxels of 0.301 x 0.386 x 0.314 mm, 5 cm
// depth; fixtures/transducers/x4-volume.json) with the paper's instrument
// (3 mm shaft, 170 mm long, marker of example 2).
// Arg 0: shaft level along x at 30 mm depth (the water-tank experiment);
// Arg 1: shaft pitched 45 deg, crossing the whole depth (the calibration's
// steepest pitch is 60, its widest region); Arg 2: as 0 with a speckled
// background (water with scatterers).
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>

#include "rigs/ultrasound/volume_twin.h"

namespace calbench::rigs {
namespace {

const std::filesystem::path kFixtures = CALBENCH_FIXTURES_DIR;


MarkedInstrument Instrument(double water) {
  MarkedInstrument m{ReadMarkerShapeFile((kFixtures / "markers/stoll2012-example2.json").string())};
  m.echo.water = water;
  return m;
}

void BM_RenderX4Volume(benchmark::State& state) {
  const VolumeProbe probe = ReadVolumeProbeFile((kFixtures / "transducers/x4-volume.json").string());
  const VolumeTwin twin(probe, Instrument(state.range(0) == 2 ? 0.05 : 0));
  const RigidTransform pose = state.range(0) == 1 ? twin.MarkerPose({-5, 0, 25}, {1, 0, 1}, 0.5)
                                                  : twin.MarkerPose({-5, 0, 30}, {1, 0, 0}, 0.5);
  std::uint64_t index = 0;
  for (auto _ : state) benchmark::DoNotOptimize(twin.Render(pose, index++));
}
BENCHMARK(BM_RenderX4Volume)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Building the twin: the instrument's scatterers, kernels, field of view and noise tile.
void BM_BuildX4Twin(benchmark::State& state) {
  const VolumeProbe probe = ReadVolumeProbeFile((kFixtures / "transducers/x4-volume.json").string());
  const MarkedInstrument m = Instrument(0);
  for (auto _ : state) benchmark::DoNotOptimize(VolumeTwin(probe, m));
}
BENCHMARK(BM_BuildX4Twin)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace calbench::rigs
