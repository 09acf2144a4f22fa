#include "libcal/intrinsics/corners_vnl.h"

#include <gtest/gtest.h>

#include <sstream>

namespace calbench {
namespace {

TEST(CornersVnl, ReadsLevelsMissingCornersAndMissingViews) {
  std::istringstream in(
      "# filename x y level\n"
      "a.png 1.5 2.5 0\n"
      "a.png 3 4 1\n"
      "a.png - - -\n"
      "a.png 5 6 -1\n"
      "b.png - -\n"
      "c.png 1 1\n"
      "c.png 2 2\n"
      "c.png 3 3\n"
      "c.png 4 4 2\n");
  const auto views = ReadCornersVnl(in, 4, {640, 480}, "mem");
  ASSERT_EQ(views.size(), 3u);
  ASSERT_TRUE(views[0].detection);
  EXPECT_EQ(views[0].detection->NumValid(), 2);
  EXPECT_DOUBLE_EQ(views[0].detection->weights[0], 1.0);
  EXPECT_DOUBLE_EQ(views[0].detection->weights[1], 0.5);
  EXPECT_EQ(views[0].detection->pixels[0], Eigen::Vector2d(1.5, 2.5));
  EXPECT_FALSE(views[1].detection);
  ASSERT_TRUE(views[2].detection);
  EXPECT_DOUBLE_EQ(views[2].detection->weights[3], 0.25);
  EXPECT_EQ(views[2].detection->imager.width, 640);
}

TEST(CornersVnl, MalformedLineNamesItsNumber) {
  std::istringstream in("# filename x y level\na.png 1 2 0\na.png 1 x 0\n");
  try {
    ReadCornersVnl(in, 2, {}, "corners.vnl");
    FAIL() << "no error";
  } catch (const CornersFileError& e) {
    EXPECT_EQ(e.line(), 3);
    EXPECT_NE(std::string(e.what()).find("corners.vnl:3:"), std::string::npos) << e.what();
  }
}

TEST(CornersVnl, WrongCornerCountIsAnError) {
  std::istringstream in("a.png 1 2 0\na.png 1 2 0\na.png 1 2 0\n");
  EXPECT_THROW(ReadCornersVnl(in, 4, {}, "m"), CornersFileError);
  std::istringstream fields("a.png 1 2 0 7\n");
  EXPECT_THROW(ReadCornersVnl(fields, 1, {}, "m"), CornersFileError);
}

TEST(CornersVnl, WriteThenReadRoundTrips) {
  BoardDetection d;
  d.pixels = {{1.25, 2.5}, {0, 0}, {7, 8}};
  d.weights = {1.0, 0.0, 0.5};
  std::ostringstream out;
  WriteCornersVnl(out, {{"x.png", d}, {"y.png", std::nullopt}}, 3);
  std::istringstream in(out.str());
  const auto views = ReadCornersVnl(in, 3, {}, "m");
  ASSERT_EQ(views.size(), 2u);
  ASSERT_TRUE(views[0].detection);
  EXPECT_EQ(views[0].detection->pixels[0], d.pixels[0]);
  EXPECT_EQ(views[0].detection->weights, d.weights);
  EXPECT_FALSE(views[1].detection);
}

}  // namespace
}  // namespace calbench
