#include "libcal/needle/smooth_differentiator.h"

#include <stdexcept>
#include <string>

namespace calbench {
namespace {

double Binomial(int n, int k) {
  if (k < 0 || k > n) return 0;
  double c = 1;
  for (int i = 1; i <= k; ++i) c = c * (n - k + i) / i;
  return c;
}

}  // namespace

SmoothDifferentiator::SmoothDifferentiator(int length) {
  if (length < 5 || length % 2 == 0 || length > 41) {
    throw std::invalid_argument("smooth differentiator length must be odd, 5 .. 41 (got " +
                                std::to_string(length) + ")");
  }
  const int m = (length - 3) / 2;
  const double scale = 1.0 / double(1ull << (2 * m + 1));
  for (int k = 1; k <= m + 1; ++k) {
    coefficients_.push_back(scale * (Binomial(2 * m, m - k + 1) - Binomial(2 * m, m - k - 1)));
  }
}

void SmoothDifferentiator::Apply(std::span<const float> values,
                                 std::vector<float>* derivative) const {
  const int n = int(values.size()), h = half_length();
  derivative->assign(values.size(), 0.0f);
  for (int i = h; i < n - h; ++i) {
    double acc = 0;
    for (int k = 1; k <= h; ++k) {
      acc += coefficients_[std::size_t(k - 1)] *
             (double(values[std::size_t(i + k)]) - double(values[std::size_t(i - k)]));
    }
    (*derivative)[std::size_t(i)] = float(acc);
  }
}

std::vector<float> SmoothDifferentiator::Apply(std::span<const float> values) const {
  std::vector<float> d;
  Apply(values, &d);
  return d;
}

}  // namespace calbench
