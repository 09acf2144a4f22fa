#include "libcal/camera/detection.h"

#include <gtest/gtest.h>

#include "libcal/camera/opencv_api.h"

namespace calbench {
namespace {

TEST(Detection, RealChessboardAllCornersRowByRow) {
  const ImageU8 image = ReadImage(CALBENCH_REAL_DATA_DIR "/opencv-stereo-right/right01.jpg");
  const auto d = DetectChessboard(image, {9, 6, 25});
  ASSERT_TRUE(d);
  EXPECT_EQ(d->NumValid(), 54);
  EXPECT_EQ(d->imager.width, 640);
  // Row by row: consecutive corners of a row are ~one square apart, the
  // jump to the next row is longer.
  EXPECT_LT((d->pixels[1] - d->pixels[0]).norm(), (d->pixels[9] - d->pixels[8]).norm());
}

TEST(Detection, BlankImageHasNoTarget) {
  const ImageU8 blank(320, 240, 200);
  EXPECT_FALSE(DetectChessboard(blank, {9, 6, 25}));
  EXPECT_FALSE(DetectAprilGrid(blank, {6, 6, 30, 0.3, 0}));
}

// A 1 px image made adaptiveThreshold assert; a 65535-wide strip made
// remap assert: both aborted the whole run. Now each is refused, saying why.
TEST(Detection, DegenerateImagesAreRefusedNotSearched) {
  for (const ImageU8& image : {ImageU8(1, 1, 0), ImageU8(65535, 1, 128), ImageU8(20, 600, 50)}) {
    const ChessboardOutcome o = DetectChessboardReported(image, {9, 6, 25});
    EXPECT_FALSE(o.detection);
    EXPECT_NE(o.refusal.find("too small"), std::string::npos) << o.refusal;
    EXPECT_EQ(o.Describe({}), o.refusal);
  }
  const ChessboardOutcome huge = DetectChessboardReported(ImageU8(20000, 40), {9, 6, 25});
  EXPECT_NE(huge.refusal.find("exceeds"), std::string::npos) << huge.refusal;
  // OpenCV refuses a 2 x N pattern by exception: a refusal, not a throw.
  const ChessboardOutcome thin = DetectChessboardReported(ImageU8(320, 240, 200), {2, 6, 25});
  EXPECT_NE(thin.refusal.find("more than 2"), std::string::npos) << thin.refusal;
  EXPECT_FALSE(FindChessboardCornersQuick(ImageU8(1, 1), 9, 6));
}

// The budget is checked between locators: with none left after the first,
// a blank image reports the budget, not "not found"; with the default one
// every locator runs.
TEST(Detection, BudgetStopsBetweenLocators) {
  const ImageU8 blank(640, 480, 200);
  ChessboardDetectOptions tiny;
  tiny.budget_s = 1e-9;
  const ChessboardOutcome stopped = DetectChessboardReported(blank, {9, 6, 25}, tiny);
  EXPECT_TRUE(stopped.budget_exceeded);
  EXPECT_NE(stopped.Describe(tiny).find("budget of 1e-09 s exceeded"), std::string::npos);
  const ChessboardOutcome full = DetectChessboardReported(blank, {9, 6, 25});
  EXPECT_FALSE(full.budget_exceeded);
  EXPECT_EQ(full.Describe({}), "board NOT FOUND");
  // A board is still found within a tiny budget when the first locator finds it.
  const ImageU8 real = ReadImage(CALBENCH_REAL_DATA_DIR "/opencv-stereo-right/right01.jpg");
  EXPECT_TRUE(DetectChessboardReported(real, {9, 6, 25}, tiny).detection);
}

TEST(Detection, AprilGridPointsFollowKalibr) {
  const AprilGridSpec g{6, 6, 30, 0.3, 0};
  const auto p = TargetPoints(g);
  ASSERT_EQ(p.size(), 144u);
  // Tag 0: bottom-left, bottom-right, top-right, top-left, y up.
  EXPECT_EQ(p[0], Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(p[1], Eigen::Vector3d(30, 0, 0));
  EXPECT_EQ(p[2], Eigen::Vector3d(30, 30, 0));
  EXPECT_EQ(p[3], Eigen::Vector3d(0, 30, 0));
  // Tag 7 is the second tag of the second row: pitch 39 mm.
  EXPECT_NEAR(p[28].x(), 39, 1e-12);
  EXPECT_NEAR(p[28].y(), 39, 1e-12);
}

}  // namespace
}  // namespace calbench
