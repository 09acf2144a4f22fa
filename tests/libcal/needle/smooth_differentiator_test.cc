#include "libcal/needle/smooth_differentiator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace calbench {
namespace {

// Holoborodko's table for exactness on 1, x, x^2.
TEST(SmoothDifferentiator, CoefficientsAreHolobordkosTable) {
  const std::vector<std::pair<int, std::vector<double>>> table = {
      {5, {2.0 / 8, 1.0 / 8}},
      {7, {5.0 / 32, 4.0 / 32, 1.0 / 32}},
      {9, {14.0 / 128, 14.0 / 128, 6.0 / 128, 1.0 / 128}},
      {11, {42.0 / 512, 48.0 / 512, 27.0 / 512, 8.0 / 512, 1.0 / 512}}};
  for (const auto& [n, expected] : table) {
    const SmoothDifferentiator d(n);
    EXPECT_EQ(d.length(), n);
    ASSERT_EQ(d.coefficients().size(), expected.size()) << n;
    for (std::size_t k = 0; k < expected.size(); ++k) EXPECT_DOUBLE_EQ(d.coefficients()[k], expected[k]) << n;
  }
}

// Exact on quadratics at every interior sample (float samples: 1e-3 of
// values ~1e3), not on cubics (the family is exact to degree 2 only).
TEST(SmoothDifferentiator, ExactOnQuadratics) {
  const SmoothDifferentiator d(9);
  std::vector<float> q, c;
  for (int i = 0; i < 40; ++i) {
    q.push_back(float(3 - 2 * i + 0.7 * i * i));
    c.push_back(float(0.05 * i * i * i));
  }
  const std::vector<float> dq = d.Apply(q), dc = d.Apply(c);
  for (int i = 4; i < 36; ++i) EXPECT_NEAR(dq[std::size_t(i)], -2 + 1.4 * i, 2e-3) << i;
  for (int i = 0; i < 4; ++i) EXPECT_EQ(dq[std::size_t(i)], 0.0f);
  // Cubic a i^3: the filter adds a * 2 sum_k c_k k^3 = a * 704 / 128.
  EXPECT_NEAR(dc[20] - 0.15 * 20 * 20, 0.05 * 704.0 / 128, 1e-3);
}

// The smoothing: a slow sine (0.05 pi per sample) is differentiated to
// within 3 %, a fast one (0.8 pi) is all but removed (an ideal derivative
// would amplify it 2.5 times), and white noise comes out much weaker than
// through a central difference.
TEST(SmoothDifferentiator, SuppressesHighFrequencies) {
  const SmoothDifferentiator d(9);
  for (const double w : {0.05 * M_PI, 0.8 * M_PI}) {
    std::vector<float> s;
    for (int i = 0; i < 60; ++i) s.push_back(float(std::sin(w * i)));
    const std::vector<float> ds = d.Apply(s);
    const double amplitude = std::abs(ds[40] / std::cos(w * 40));  // cos(2 pi), cos(32 pi) = 1
    if (w < 1) {
      EXPECT_NEAR(amplitude, w, 0.03 * w);
    } else {
      EXPECT_LT(amplitude, 0.01);
    }
  }
  double gain = 0;
  for (double c : d.coefficients()) gain += 2 * c * c;
  EXPECT_LT(std::sqrt(gain), 0.25);  // central difference: sqrt(2) / 2 = 0.71
}

TEST(SmoothDifferentiator, RefusesEvenOrShortLengths) {
  EXPECT_THROW(SmoothDifferentiator(8), std::invalid_argument);
  EXPECT_THROW(SmoothDifferentiator(3), std::invalid_argument);
}

}  // namespace
}  // namespace calbench
