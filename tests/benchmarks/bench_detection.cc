// Chessboard detection time per image on the hard 1920 x 1080 wide-angle
// set (tests/libcal/camera/hard_views.h: typical, 65-70 deg steep, partly
// outside the image, absent), on one core (OpenCV's own threads limited to
// 1, as cal-intrinsics runs them with --jobs > 1). One benchmark per view:
// the worst view is the bound the per-image budget has to cover.
#include <benchmark/benchmark.h>

#include "libcal/camera/detection.h"
#include "libcal/camera/opencv_api.h"
#include "tests/libcal/camera/hard_views.h"

namespace calbench {
namespace {

const std::vector<hardviews::RenderedView>& Set() {
  static const std::vector<hardviews::RenderedView> set = hardviews::Render();
  return set;
}

void BM_DetectChessboardHardView(benchmark::State& state) {
  LimitOpenCvThreads(1);
  const hardviews::RenderedView& v = Set()[std::size_t(state.range(0))];
  state.SetLabel(v.view.name);
  bool found = false, budget = false;
  for (auto _ : state) {
    const ChessboardOutcome o = DetectChessboardReported(v.image, hardviews::kSpec);
    found = o.detection.has_value();
    budget = o.budget_exceeded;
    benchmark::DoNotOptimize(o);
  }
  state.counters["found"] = found;
  state.counters["budget_exceeded"] = budget;
}
BENCHMARK(BM_DetectChessboardHardView)->DenseRange(0, 6)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_DetectChessboardQuickHardView(benchmark::State& state) {
  LimitOpenCvThreads(1);
  const hardviews::RenderedView& v = Set()[std::size_t(state.range(0))];
  state.SetLabel(v.view.name);
  for (auto _ : state) benchmark::DoNotOptimize(DetectChessboard(v.image, hardviews::kSpec, {.quick_locator = true}));
}
BENCHMARK(BM_DetectChessboardQuickHardView)->DenseRange(0, 6)->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace
}  // namespace calbench
