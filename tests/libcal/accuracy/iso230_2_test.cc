#include "libcal/accuracy/iso230_2.h"

#include <gtest/gtest.h>

#include <stdexcept>

namespace calbench::accuracy {
namespace {

// Hand-built 5 targets x 5 cycles data set (deviations in um). Each set is
// a mean c plus a zero-mean pattern whose n-1 standard deviation is exact:
//   {-1,-1,0,1,1}: sum sq 4, s = sqrt(4/4) = 1
//   {-2,-2,0,2,2}: sum sq 16, s = 2
//   {-3,-3,0,3,3}: sum sq 36, s = 3
//   { 0, 0,0,0,0}: s = 0
// Values are listed in shuffled order (cycle order does not matter).
//
//  i  P_i  up (mean, s)  down (mean, s)  B_i  x̄_i  R↑ R↓  R_i = max(2s↑+2s↓+|B|, R↑, R↓)
//  1    0   2, 1          -1, 2           3   0.5   4  8   max(2+4+3, 4, 8)  = 9
//  2   25   4, 0           3, 1           1   3.5   0  4   max(0+2+1, 0, 4)  = 4
//  3   50  -1, 3           0, 1          -1  -0.5  12  4   max(6+2+1, 12, 4) = 12
//  4   75   1, 1          -5, 0           6  -2     4  0   max(2+0+6, 4, 0)  = 8
//  5  100   0, 2           2, 2          -2   1     8  8   max(4+4+2, 8, 8)  = 10
std::vector<TargetDeviations> HandData() {
  return {
      {0, {3, 1, 2, 1, 3}, {1, -3, -1, -3, 1}},
      {25, {4, 4, 4, 4, 4}, {4, 2, 3, 2, 4}},
      {50, {2, -4, -1, 2, -4}, {0, 1, -1, 1, -1}},
      {75, {2, 0, 1, 0, 2}, {-5, -5, -5, -5, -5}},
      {100, {-2, 2, 0, -2, 2}, {4, 0, 2, 4, 0}},
  };
}

TEST(Iso230_2, PerTargetFiguresMatchHandComputation) {
  const AxisFigures a = EvaluateIso230(HandData());
  ASSERT_EQ(a.targets.size(), 5u);
  const double mean_up[] = {2, 4, -1, 1, 0}, mean_down[] = {-1, 3, 0, -5, 2};
  const double s_up[] = {1, 0, 3, 1, 2}, s_down[] = {2, 1, 1, 0, 2};
  const double b[] = {3, 1, -1, 6, -2}, r[] = {9, 4, 12, 8, 10};
  for (int i = 0; i < 5; ++i) {
    const TargetFigures& f = a.targets[i];
    EXPECT_NEAR(f.mean_up, mean_up[i], 1e-12) << i;
    EXPECT_NEAR(f.mean_down, mean_down[i], 1e-12) << i;
    EXPECT_NEAR(f.s_up, s_up[i], 1e-12) << i;
    EXPECT_NEAR(f.s_down, s_down[i], 1e-12) << i;
    EXPECT_NEAR(f.reversal, b[i], 1e-12) << i;
    EXPECT_NEAR(f.mean, 0.5 * (mean_up[i] + mean_down[i]), 1e-12) << i;
    EXPECT_NEAR(f.repeatability_up, 4 * s_up[i], 1e-12) << i;
    EXPECT_NEAR(f.repeatability_down, 4 * s_down[i], 1e-12) << i;
    EXPECT_NEAR(f.repeatability, r[i], 1e-12) << i;
  }
}

TEST(Iso230_2, AxisFiguresMatchHandComputation) {
  const AxisFigures a = EvaluateIso230(HandData());
  EXPECT_NEAR(a.reversal, 6, 1e-12);             // max |B_i| = |6|
  EXPECT_NEAR(a.mean_reversal, 7.0 / 5, 1e-12);  // (3+1-1+6-2)/5
  EXPECT_NEAR(a.repeatability_up, 12, 1e-12);    // max(4,0,12,4,8)
  EXPECT_NEAR(a.repeatability_down, 8, 1e-12);   // max(8,4,4,0,8)
  EXPECT_NEAR(a.repeatability, 12, 1e-12);       // max(9,4,12,8,10)
  EXPECT_NEAR(a.systematic_up, 5, 1e-12);        // 4 - (-1)
  EXPECT_NEAR(a.systematic_down, 8, 1e-12);      // 3 - (-5)
  EXPECT_NEAR(a.systematic, 9, 1e-12);           // max of all means 4, min -5
  EXPECT_NEAR(a.mean_bidirectional, 5.5, 1e-12); // 3.5 - (-2)
  // x̄↑+2s↑: 4,4,5,3,4   x̄↑-2s↑: 0,4,-7,-1,-4   -> A↑ = 5 - (-7) = 12
  EXPECT_NEAR(a.accuracy_up, 12, 1e-12);
  // x̄↓+2s↓: 3,5,2,-5,6  x̄↓-2s↓: -5,1,-2,-5,-2  -> A↓ = 6 - (-5) = 11
  EXPECT_NEAR(a.accuracy_down, 11, 1e-12);
  EXPECT_NEAR(a.accuracy, 13, 1e-12);            // max(5,6) - min(-7,-5)
}

TEST(Iso230_2, RejectsRaggedOrTooSmallData) {
  auto d = HandData();
  d[2].down.pop_back();
  EXPECT_THROW(EvaluateIso230(d), std::invalid_argument);
  const auto full = HandData();
  EXPECT_THROW(EvaluateIso230(std::span(full).first(1)), std::invalid_argument);
  std::vector<TargetDeviations> one_cycle = {{0, {1}, {1}}, {1, {1}, {1}}};
  EXPECT_THROW(EvaluateIso230(one_cycle), std::invalid_argument);
}

TEST(Iso230_2, TargetsKeepEndsAndStayIrregularWithinQuarterPitch) {
  const auto p = Iso230Targets(10, 90, 9);  // pitch 10
  ASSERT_EQ(p.size(), 9u);
  EXPECT_DOUBLE_EQ(p.front(), 10);
  EXPECT_DOUBLE_EQ(p.back(), 90);
  bool irregular = false;
  for (int i = 1; i < 8; ++i) {
    EXPECT_LE(std::abs(p[i] - (10 + 10 * i)), 2.5) << i;
    irregular |= std::abs(p[i] - (10 + 10 * i)) > 0.5;
    EXPECT_GT(p[i], p[i - 1]);
  }
  EXPECT_TRUE(irregular);
}

TEST(Iso230_2, CycleApproachesEveryTargetFromBothSidesWithOverrun) {
  const std::vector<double> t = {10, 20, 30};
  const auto stops = Iso230Cycle(t, 2, 3);
  // Per cycle: overrun, 3 up, overrun, 3 down.
  ASSERT_EQ(stops.size(), 16u);
  EXPECT_DOUBLE_EQ(stops[0].position, 7);
  EXPECT_EQ(stops[0].target, -1);
  EXPECT_EQ(stops[1].target, 0);
  EXPECT_EQ(stops[1].approach, Approach::up);
  EXPECT_DOUBLE_EQ(stops[4].position, 33);
  EXPECT_EQ(stops[5].target, 2);
  EXPECT_EQ(stops[5].approach, Approach::down);
  EXPECT_EQ(stops[7].target, 0);
  EXPECT_EQ(stops[8].cycle, 1);
  // Every stop's approach direction matches the actual previous position.
  double prev = stops[0].position;
  for (size_t k = 1; k < stops.size(); ++k) {
    if (stops[k].target >= 0) {
      EXPECT_EQ(stops[k].approach, stops[k].position > prev ? Approach::up : Approach::down) << k;
    }
    prev = stops[k].position;
  }
}

}  // namespace
}  // namespace calbench::accuracy
