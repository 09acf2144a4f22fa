// Holoborodko's smooth noise-robust differentiators (P. Holoborodko,
// "Smooth noise robust differentiators", 2008), the needle paper's edge
// detector along a line of pixels (N = 9). The centred filter of odd
// length N = 2m + 3 is exact on polynomials of degree <= 2 and its
// frequency response has a zero of maximal order at the Nyquist
// frequency, so pixel noise is suppressed far more than by a central
// difference:
//   f'(x) ~ sum_{k=1..m+1} c_k (f(x + k) - f(x - k)),
//   c_k = (C(2m, m - k + 1) - C(2m, m - k - 1)) / 2^(2m + 1)
// (N = 9: c = 14, 14, 6, 1 over 128).
#pragma once

#include <span>
#include <vector>

namespace calbench {

class SmoothDifferentiator {
 public:
  // length: odd, >= 5 (5, 7, 9, 11, ...). Throws std::invalid_argument.
  explicit SmoothDifferentiator(int length = 9);

  int length() const { return 2 * int(coefficients_.size()) + 1; }
  int half_length() const { return int(coefficients_.size()); }
  // c_1 .. c_{m+1}, for unit sample spacing.
  const std::vector<double>& coefficients() const { return coefficients_; }

  // The derivative at every sample (per sample spacing); the half_length()
  // samples at each end, where the filter does not fit, are 0.
  void Apply(std::span<const float> values, std::vector<float>* derivative) const;
  std::vector<float> Apply(std::span<const float> values) const;

 private:
  std::vector<double> coefficients_;
};

}  // namespace calbench
