// Chessboard detection on the hard set (hard_views.h: 1920 x 1080 wide
// angle; steep, partial and absent boards), scored against the twin's true
// corners. The old fallback (classic search without its fast check) did not
// return on such steep views; every view here must come back with a
// decision, and every board found must be the true one.
#include <gtest/gtest.h>

#include <cstdio>

#include "libcal/camera/detection.h"
#include "libcal/camera/opencv_api.h"
#include "tests/libcal/camera/hard_views.h"

namespace calbench {
namespace {

const std::vector<hardviews::RenderedView>& Set() {
  static const std::vector<hardviews::RenderedView> set = hardviews::Render();
  return set;
}

// RMS against the truth in either order of the symmetric board.
double OrderedRms(const std::vector<Eigen::Vector2d>& found, const std::vector<Eigen::Vector2d>& truth) {
  double a = 0, b = 0;
  for (std::size_t i = 0; i < found.size(); ++i) {
    a += (found[i] - truth[i]).squaredNorm();
    b += (found[i] - truth[truth.size() - 1 - i]).squaredNorm();
  }
  return std::sqrt(std::min(a, b) / double(found.size()));
}

TEST(DetectionHardViews, EveryViewIsDecidedAndEveryBoardFoundIsTrue) {
  int typical_found = 0;
  for (const auto& v : Set()) {
    const ChessboardOutcome o = DetectChessboardReported(v.image, hardviews::kSpec);
    std::printf("%-16s visible %2d/70: %s, %.2f s\n", v.view.name.c_str(), v.visible_corners,
                o.detection ? "found" : o.Describe({}).c_str(), o.seconds);
    EXPECT_EQ(o.refusal, "") << v.view.name;
    const bool full = v.visible_corners == hardviews::kCols * hardviews::kRows;
    if (o.detection) {
      ASSERT_TRUE(full) << v.view.name << ": a board found where it is not wholly visible";
      // A wrong label is off by a square (>= 10 px here). Typical views are
      // refined to a few hundredths of a pixel; 65-70 deg views, whose
      // squares are foreshortened to ~10 px, to ~0.1 px (the 2 x 2
      // supersampled render's own edge error is part of that).
      const double rms = OrderedRms(o.detection->pixels, v.truth);
      const bool typical = v.view.name.starts_with("typical");
      EXPECT_LT(rms, typical ? 0.05 : 0.25) << v.view.name;
      typical_found += typical;
    }
  }
  EXPECT_EQ(typical_found, 3);
}

// The classic locator runs on the image downscaled to 1024 px; its corners
// are mapped back and refined at full resolution.
TEST(DetectionHardViews, DownscaledClassicLocatorMapsCornersBack) {
  const auto& v = Set().front();
  const auto quick = FindChessboardCornersQuick(v.image, hardviews::kCols, hardviews::kRows);
  ASSERT_TRUE(quick);
  EXPECT_LT(OrderedRms(*quick, v.truth), 0.3);
  const auto refined = DetectChessboard(v.image, hardviews::kSpec, {.quick_locator = true});
  ASSERT_TRUE(refined);
  EXPECT_LT(OrderedRms(refined->pixels, v.truth), 0.05);
}

// On a view with no board the budget mechanism reports itself when the
// budget is too small for the later locators.
TEST(DetectionHardViews, TinyBudgetIsReportedOnTheAbsentBoard) {
  const auto& absent = Set().back();
  ASSERT_FALSE(absent.view.board_present);
  ChessboardDetectOptions tiny;
  tiny.budget_s = 0.001;
  const ChessboardOutcome o = DetectChessboardReported(absent.image, hardviews::kSpec, tiny);
  EXPECT_FALSE(o.detection);
  EXPECT_TRUE(o.budget_exceeded);
  EXPECT_NE(o.Describe(tiny).find("budget"), std::string::npos);
}

}  // namespace
}  // namespace calbench
