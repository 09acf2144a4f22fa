// Needle feature extraction per 1288 x 964 frame (the needle paper's
// camera, ray-traced banded needle over a cluttered plane), on one core:
// tracking from the previous frame's centreline (the live case; goal <= 5
// ms, the paper: 50 ms on a Core 2 Duo) and a first frame (Canny + Hough
// initial line). Fresh sensor noise per frame, so no two iterations see the
// same pixels.
#include <benchmark/benchmark.h>

#include "libcal/camera/opencv_api.h"
#include "libcal/needle/feature_extraction.h"
#include "tests/libcal/needle/needle_test_scenes.h"

namespace calbench {
namespace {

NeedleExtractionOptions Options() { return {}; }  // the defaults, as the tracker runs

struct Frames {
  std::vector<ImageU8> images;
  ImageLine2 line;
};

const Frames& Set() {
  static const Frames frames = [] {
    SimulatedCamera camera("needle", NeedlePaperCamera(), test::NeedleRenderOptions());
    camera.SetScene(test::NeedleScene(test::NeedleShot{}));
    const ImageF32 irradiance = camera.RenderIrradiance();
    Frames f;
    for (std::uint64_t seed = 1; seed <= 8; ++seed) f.images.push_back(camera.ApplySensor(irradiance, seed));
    f.line = ExtractNeedleFeatures(f.images.front(), Options()).centreline;
    return f;
  }();
  return frames;
}

void Run(benchmark::State& state, bool tracking) {
  LimitOpenCvThreads(1);
  const Frames& f = Set();
  std::size_t k = 0, found = 0, frames = 0;
  for (auto _ : state) {
    const ImageU8& image = f.images[k++ % f.images.size()];
    const NeedleExtraction x = tracking ? ExtractNeedleFeatures(image, Options(), f.line)
                                        : ExtractNeedleFeatures(image, Options());
    found += x.found;
    ++frames;
    benchmark::DoNotOptimize(x);
  }
  state.counters["found"] = double(found) / double(std::max<std::size_t>(1, frames));
}

void BM_NeedleExtractionTracking(benchmark::State& state) { Run(state, true); }
BENCHMARK(BM_NeedleExtractionTracking)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_NeedleExtractionFirstFrame(benchmark::State& state) { Run(state, false); }
BENCHMARK(BM_NeedleExtractionFirstFrame)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

}  // namespace
}  // namespace calbench
