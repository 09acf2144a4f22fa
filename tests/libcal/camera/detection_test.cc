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
