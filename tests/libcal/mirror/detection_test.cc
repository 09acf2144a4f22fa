#include "libcal/mirror/detection.h"

#include <gtest/gtest.h>

namespace calbench {
namespace {

TEST(MaskCornerGrid, PaintsTheGrownGridAndNothingElse) {
  ImageU8 image(200, 200, 0);
  std::vector<Eigen::Vector2d> corners;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) corners.emplace_back(50 + 20 * c, 60 + 20 * r);
  MaskCornerGrid(corners, 4, 3, 1.0, 200, &image);
  EXPECT_EQ(image.at(50, 60), 200);   // a corner
  EXPECT_EQ(image.at(31, 41), 200);   // one square beyond the first corner
  EXPECT_EQ(image.at(129, 119), 200); // one square beyond the last corner
  EXPECT_EQ(image.at(25, 60), 0);
  EXPECT_EQ(image.at(135, 100), 0);
  EXPECT_EQ(image.at(80, 125), 0);
}

}  // namespace
}  // namespace calbench
