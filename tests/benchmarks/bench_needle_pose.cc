// The needle pose per frame: the closed form (unprojection through the
// paper's OPENCV5 lens + eqs. 2-21) for 3-7 edge points, and the Ceres
// reprojection refinement with covariance. The extraction is benchmarked
// in bench_needle_extraction.cc; the two together make the per-frame cost.
#include <benchmark/benchmark.h>

#include <random>

#include "libcal/needle/needle_pose.h"

namespace calbench {
namespace {

std::vector<Eigen::Vector2d> NoisyEdges(const LensModel& lens, int p, unsigned seed) {
  const Eigen::Vector3d P1(-15, 5, 60), U = Eigen::Vector3d(0.9, 0.2, 0.35).normalized();
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, 2.5);
  std::vector<Eigen::Vector2d> q;
  for (int i = 0; i < p; ++i) q.push_back(lens.Project(P1 + 10.0 * i * U) + Eigen::Vector2d(noise(rng), noise(rng)));
  return q;
}

void BM_NeedlePoseClosedForm(benchmark::State& state) {
  const LensModel lens = NeedlePaperCamera();
  const int p = static_cast<int>(state.range(0));
  const std::vector<Eigen::Vector2d> q = NoisyEdges(lens, p, 1);
  const NeedleMarkings m = NeedleMarkings::Equal(p, 10.0, 30.0);
  for (auto _ : state) benchmark::DoNotOptimize(SolveNeedlePose(lens, q, m));
}
BENCHMARK(BM_NeedlePoseClosedForm)->DenseRange(3, 7, 2)->Unit(benchmark::kMicrosecond);

void BM_NeedlePoseRefined(benchmark::State& state) {
  const LensModel lens = NeedlePaperCamera();
  const int p = static_cast<int>(state.range(0));
  const std::vector<Eigen::Vector2d> q = NoisyEdges(lens, p, 2);
  const NeedleMarkings m = NeedleMarkings::Equal(p, 10.0, 30.0);
  const NeedlePose initial = SolveNeedlePose(lens, q, m);
  for (auto _ : state) benchmark::DoNotOptimize(RefineNeedlePose(lens, q, m, initial));
}
BENCHMARK(BM_NeedlePoseRefined)->DenseRange(3, 7, 2)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace calbench
