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

// The probability of "3 sigma" in one dimension (99.73 %), the level the
// evaluations test an estimate's error against its covariance at.
inline constexpr double kThreeSigmaProbability = 0.9973;

// Quantile of the squared Mahalanobis distance of a `dims`-dimensional
// Gaussian error under a KNOWN covariance: chi-square with dims dof.
double ChiSquareQuantile(int dims, double probability);

// The same when the covariance was itself estimated from `units`
// independent units (a jackknife or sample covariance, units - 1 dof):
// Hotelling's T^2, dims (units - 1) / (units - dims) F(dims, units - dims).
// It tends to ChiSquareQuantile as units grows. Requires units > dims.
double HotellingT2Quantile(int dims, int units, double probability);

}  // namespace calbench::chain
