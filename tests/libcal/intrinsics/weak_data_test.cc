#include "libcal/intrinsics/weak_data.h"

#include <gtest/gtest.h>

#include <climits>

namespace calbench {
namespace {

TEST(WeakData, MinViewsFollowsTheModelsIntrinsicsCount) {
  // OPENCV5 (9) on a 9x6 board: the floor of 10.
  EXPECT_EQ(MinViewsForModel(9, 54), 10);
  // A 16x12 spline (4 + 2 x 192 = 388): 2 x 54 x V >= 5 (388 + 6 V) -> V >= 24.9.
  EXPECT_EQ(MinViewsForModel(388, 54), 25);
  // mrcal's 30x18 spline (1084) on 10x10 corners: 5 x 1084 / 170 -> 32.
  EXPECT_EQ(MinViewsForModel(1084, 100), 32);
  // 15 corners per view never give 5 measurements per unknown.
  EXPECT_EQ(MinViewsForModel(9, 15), INT_MAX);
}

IntrinsicsSolution Solved(int views, int corners_per_view) {
  IntrinsicsSolution s;
  s.model = LensModel("LENSMODEL_OPENCV5", {500, 500, 320, 240, 0, 0, 0, 0, 0}, {640, 480});
  for (int v = 0; v < views; ++v) s.used_views.push_back(v);
  s.num_corners = views * corners_per_view;
  return s;
}

TEST(WeakData, FewViewsWarnsBelowTheRuleOnly) {
  const auto w = FewViewsWarning(Solved(9, 54));
  ASSERT_TRUE(w);
  EXPECT_EQ(w->code, "few_views");
  EXPECT_NE(w->message.find("9 views of ~54 corners"), std::string::npos) << w->message;
  EXPECT_FALSE(FewViewsWarning(Solved(10, 54)));
}

TEST(WeakData, SmallValidRegionWarnsUnderTheShare) {
  const auto w = SmallValidRegionWarning(0.06, 0.5, 0.103);
  ASSERT_TRUE(w);
  EXPECT_EQ(w->code, "small_valid_region");
  EXPECT_NE(w->message.find("covers 6% of the imager, under 50%"), std::string::npos) << w->message;
  EXPECT_FALSE(SmallValidRegionWarning(0.5, 0.5, 0.1));
}

TEST(WeakData, CrossCheckVerdictBecomesAWarning) {
  HalvesCrossCheck c;
  c.diff.rms_px = 0.81;
  c.expected_rms_px = 0.36;
  c.compared_cells = 100;
  c.agree = false;
  const auto w = CrossCheckWarning(c);
  ASSERT_TRUE(w);
  EXPECT_EQ(w->code, "cross_check_disagrees");
  EXPECT_NE(w->message.find("0.810 px RMS, 2.3x the 0.360 px"), std::string::npos) << w->message;
  c.agree = true;
  EXPECT_FALSE(CrossCheckWarning(c));
  c.compared_cells = 0;
  ASSERT_TRUE(CrossCheckWarning(c));
  EXPECT_EQ(CrossCheckWarning(c)->code, "cross_check_empty");
}

TEST(WeakData, LargerBoardWarnsWithBothSizes) {
  EXPECT_FALSE(LargerBoardWarning(8, 6, std::nullopt));
  const auto w = LargerBoardWarning(8, 6, std::pair{9, 6});
  ASSERT_TRUE(w);
  EXPECT_EQ(w->code, "larger_board");
  EXPECT_NE(w->message.find("a 9x6 board, larger than the declared 8x6"), std::string::npos) << w->message;
}

}  // namespace
}  // namespace calbench
