#include "libcal/chain/statistics.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

// Boost.Math's distributions are used here only (the project's one wrapper
// of them).
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/fisher_f.hpp>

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

double ChiSquareQuantile(int dims, double probability) {
  if (dims < 1 || !(probability > 0 && probability < 1))
    throw std::invalid_argument("chi-square quantile: needs dims >= 1 and a probability in (0, 1)");
  return boost::math::quantile(boost::math::chi_squared_distribution<double>(dims), probability);
}

double HotellingT2Quantile(int dims, int units, double probability) {
  if (dims < 1 || units <= dims || !(probability > 0 && probability < 1))
    throw std::invalid_argument("Hotelling T^2 quantile: needs dims >= 1, more units (" + std::to_string(units) +
                                ") than dims (" + std::to_string(dims) + ") and a probability in (0, 1)");
  const double p = dims, g = units;
  return p * (g - 1) / (g - p) * boost::math::quantile(boost::math::fisher_f_distribution<double>(p, g - p), probability);
}

}  // namespace calbench::chain
