#include "libcal/chain/statistics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace calbench::chain {
namespace {

TEST(Statistics, SummaryOfKnownValues) {
  const std::vector<double> v = {1, -2, 3, -4};
  const Summary s = Summarize(v);
  EXPECT_EQ(s.count, 4);
  EXPECT_DOUBLE_EQ(s.mean, -0.5);
  EXPECT_DOUBLE_EQ(s.max, 4);
  EXPECT_NEAR(s.rms, std::sqrt(30.0 / 4), 1e-12);
}

TEST(Statistics, ChiSquareQuantilesAreTheTabulatedOnes) {
  // Reference values: scipy.stats.chi2.ppf.
  EXPECT_NEAR(ChiSquareQuantile(3, 0.95), 7.8147, 1e-4);
  EXPECT_NEAR(ChiSquareQuantile(6, kThreeSigmaProbability), 20.0619, 1e-4);
}

TEST(Statistics, HotellingQuantileWidensForFewUnitsAndTendsToTheChiSquare) {
  // Reference: p (g - 1) / (g - p) * scipy.stats.f.ppf(q, p, g - p).
  EXPECT_NEAR(HotellingT2Quantile(6, 27, 0.95), 19.112, 1e-3);
  EXPECT_NEAR(HotellingT2Quantile(6, 19, kThreeSigmaProbability), 52.54, 0.01);
  EXPECT_NEAR(HotellingT2Quantile(6, 2000, kThreeSigmaProbability), ChiSquareQuantile(6, kThreeSigmaProbability), 0.2);
  EXPECT_GT(HotellingT2Quantile(6, 13, 0.95), HotellingT2Quantile(6, 40, 0.95));
}

TEST(Statistics, QuantilesRefuseWhatHasNoDistribution) {
  EXPECT_THROW(HotellingT2Quantile(6, 6, 0.95), std::invalid_argument);  // units must exceed dims
  EXPECT_THROW(ChiSquareQuantile(0, 0.95), std::invalid_argument);
  EXPECT_THROW(ChiSquareQuantile(6, 1.0), std::invalid_argument);
}

}  // namespace
}  // namespace calbench::chain
