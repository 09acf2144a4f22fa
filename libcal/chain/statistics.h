// Summary statistics shared by the chain evaluations (Table I, ASTM
// F2554-style figures): one definition of each.
#pragma once

#include <span>

namespace calbench::chain {

double Mean(std::span<const double> v);
// Sample standard deviation (n - 1); 0 for fewer than 2 values.
double SampleStd(std::span<const double> v);
// Linear interpolation between order statistics (p in 0..100).
double Percentile(std::span<const double> v, double p);

// Of values (signed or magnitudes): mean, RMS, max |v|, 95th percentile
// of |v|, sample std.
struct Summary {
  int count = 0;
  double mean = 0, std = 0, rms = 0, max = 0, p95 = 0;
};
Summary Summarize(std::span<const double> v);

}  // namespace calbench::chain
