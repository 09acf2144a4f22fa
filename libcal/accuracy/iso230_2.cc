#include "libcal/accuracy/iso230_2.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace calbench::accuracy {

namespace {

double Mean(const std::vector<double>& x) {
  return std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(x.size());
}

// Estimator of the unidirectional standard uncertainty of positioning
// (clause 3.3.4): sample standard deviation with n - 1 in the denominator.
double SampleStdDev(const std::vector<double>& x, double mean) {
  double ss = 0;
  for (double v : x) ss += (v - mean) * (v - mean);
  return std::sqrt(ss / static_cast<double>(x.size() - 1));
}

TargetFigures EvaluateTarget(const TargetDeviations& d) {
  TargetFigures f;
  f.target = d.target;
  f.mean_up = Mean(d.up);
  f.mean_down = Mean(d.down);
  f.mean = 0.5 * (f.mean_up + f.mean_down);
  f.reversal = f.mean_up - f.mean_down;
  f.s_up = SampleStdDev(d.up, f.mean_up);
  f.s_down = SampleStdDev(d.down, f.mean_down);
  f.repeatability_up = 4 * f.s_up;
  f.repeatability_down = 4 * f.s_down;
  f.repeatability = std::max({2 * f.s_up + 2 * f.s_down + std::abs(f.reversal),
                              f.repeatability_up, f.repeatability_down});
  return f;
}

void Validate(std::span<const TargetDeviations> data) {
  if (data.size() < 2) throw std::invalid_argument("ISO 230-2: need at least 2 targets");
  const size_t n = data[0].up.size();
  if (n < 2) throw std::invalid_argument("ISO 230-2: need at least 2 cycles");
  for (const TargetDeviations& d : data)
    if (d.up.size() != n || d.down.size() != n)
      throw std::invalid_argument("ISO 230-2: target " + std::to_string(d.target) +
                                  " does not have " + std::to_string(n) +
                                  " deviations in each direction");
}

// max_i g(f_i) - min_i h(f_i).
template <class G, class H>
double Span(const std::vector<TargetFigures>& t, G g, H h) {
  double hi = -INFINITY, lo = INFINITY;
  for (const TargetFigures& f : t) {
    hi = std::max(hi, g(f));
    lo = std::min(lo, h(f));
  }
  return hi - lo;
}

}  // namespace

std::vector<double> Iso230Targets(double first, double last, int count) {
  if (count < 2 || !(last > first)) throw std::invalid_argument("ISO 230-2: bad target range");
  // Fractional parts of i * golden ratio are well spread in [0, 1): mapped
  // to offsets in [-pitch/4, +pitch/4).
  constexpr double kGolden = 0.6180339887498949;
  const double pitch = (last - first) / (count - 1);
  std::vector<double> p(count);
  for (int i = 0; i < count; ++i) {
    const double frac = std::fmod(i * kGolden, 1.0);
    const bool end = i == 0 || i == count - 1;
    p[i] = first + i * pitch + (end ? 0 : (frac - 0.5) * pitch / 2);
  }
  return p;
}

std::vector<CycleStop> Iso230Cycle(std::span<const double> targets, int cycles, double overrun) {
  if (targets.size() < 2 || cycles < 1 || overrun <= 0 ||
      !std::is_sorted(targets.begin(), targets.end()))
    throw std::invalid_argument("ISO 230-2: need sorted targets, cycles >= 1, overrun > 0");
  const int m = static_cast<int>(targets.size());
  std::vector<CycleStop> stops;
  for (int j = 0; j < cycles; ++j) {
    stops.push_back({j, -1, Approach::down, targets.front() - overrun});
    for (int i = 0; i < m; ++i) stops.push_back({j, i, Approach::up, targets[i]});
    stops.push_back({j, -1, Approach::up, targets.back() + overrun});
    for (int i = m - 1; i >= 0; --i) stops.push_back({j, i, Approach::down, targets[i]});
  }
  return stops;
}

AxisFigures EvaluateIso230(std::span<const TargetDeviations> data) {
  Validate(data);
  AxisFigures a;
  for (const TargetDeviations& d : data) a.targets.push_back(EvaluateTarget(d));
  const auto& t = a.targets;
  for (const TargetFigures& f : t) {
    a.reversal = std::max(a.reversal, std::abs(f.reversal));
    a.mean_reversal += f.reversal / static_cast<double>(t.size());
    a.repeatability_up = std::max(a.repeatability_up, f.repeatability_up);
    a.repeatability_down = std::max(a.repeatability_down, f.repeatability_down);
    a.repeatability = std::max(a.repeatability, f.repeatability);
  }
  using F = const TargetFigures&;
  a.systematic_up = Span(t, [](F f) { return f.mean_up; }, [](F f) { return f.mean_up; });
  a.systematic_down = Span(t, [](F f) { return f.mean_down; }, [](F f) { return f.mean_down; });
  a.systematic = Span(t, [](F f) { return std::max(f.mean_up, f.mean_down); },
                      [](F f) { return std::min(f.mean_up, f.mean_down); });
  a.mean_bidirectional = Span(t, [](F f) { return f.mean; }, [](F f) { return f.mean; });
  a.accuracy_up = Span(t, [](F f) { return f.mean_up + 2 * f.s_up; },
                       [](F f) { return f.mean_up - 2 * f.s_up; });
  a.accuracy_down = Span(t, [](F f) { return f.mean_down + 2 * f.s_down; },
                         [](F f) { return f.mean_down - 2 * f.s_down; });
  a.accuracy = Span(t, [](F f) { return std::max(f.mean_up + 2 * f.s_up, f.mean_down + 2 * f.s_down); },
                    [](F f) { return std::min(f.mean_up - 2 * f.s_up, f.mean_down - 2 * f.s_down); });
  return a;
}

}  // namespace calbench::accuracy
