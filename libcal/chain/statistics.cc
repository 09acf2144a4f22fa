#include "libcal/chain/statistics.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

namespace calbench::chain {

double Mean(std::span<const double> v) {
  if (v.empty()) return 0;
  return std::accumulate(v.begin(), v.end(), 0.0) / double(v.size());
}

double SampleStd(std::span<const double> v) {
  if (v.size() < 2) return 0;
  const double m = Mean(v);
  double ss = 0;
  for (double x : v) ss += (x - m) * (x - m);
  return std::sqrt(ss / double(v.size() - 1));
}

double Percentile(std::span<const double> v, double p) {
  if (v.empty()) return 0;
  std::vector<double> s(v.begin(), v.end());
  std::sort(s.begin(), s.end());
  const double rank = p / 100 * double(s.size() - 1);
  const size_t lo = size_t(std::floor(rank));
  const size_t hi = std::min(lo + 1, s.size() - 1);
  return s[lo] + (rank - double(lo)) * (s[hi] - s[lo]);
}

Summary Summarize(std::span<const double> v) {
  Summary s;
  s.count = int(v.size());
  if (v.empty()) return s;
  std::vector<double> magnitude;
  double ss = 0;
  for (double x : v) magnitude.push_back(std::abs(x)), ss += x * x;
  s.mean = Mean(v);
  s.std = SampleStd(v);
  s.rms = std::sqrt(ss / double(v.size()));
  s.max = *std::max_element(magnitude.begin(), magnitude.end());
  s.p95 = Percentile(magnitude, 95);
  return s;
}

}  // namespace calbench::chain
