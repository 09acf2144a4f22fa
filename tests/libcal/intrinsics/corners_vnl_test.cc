#include "libcal/intrinsics/corners_vnl.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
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

// The error for text, or "" if it reads.
std::string ErrorOf(const std::string& text, int num_corners, ImagerSize imager) {
  std::istringstream in(text);
  try {
    ReadCornersVnl(in, num_corners, imager, "c.vnl");
  } catch (const CornersFileError& e) {
    return e.what();
  }
  return "";
}

// 1 << level is undefined for level >= 32 (and was accepted): a level above
// kMaxCornerLevel is no decimation level and is refused at its line.
TEST(CornersVnl, LevelBeyondAnyPyramidIsRefusedAtItsLine) {
  for (const char* level : {"17", "32", "40", "1e9"}) {
    const std::string e = ErrorOf(std::string("a.png 1 2 0\na.png 3 4 ") + level + "\n", 2, {640, 480});
    EXPECT_NE(e.find("c.vnl:2: level"), std::string::npos) << level << ": " << e;
  }
  std::istringstream in("a.png 1 2 16\na.png 3 4 16.7\n");
  const auto views = ReadCornersVnl(in, 2, {640, 480}, "m");
  EXPECT_DOUBLE_EQ(views[0].detection->weights[0], 1.0 / 65536);
  EXPECT_DOUBLE_EQ(views[0].detection->weights[1], 1.0 / 65536);  // truncated, as mrcal
}

TEST(CornersVnl, CornerOffTheImagerIsRefusedAtItsLine) {
  EXPECT_NE(ErrorOf("a.png 1 2 0\na.png 1e6 4 0\n", 2, {640, 480}).find("c.vnl:2: corner (1e+06, 4) lies off the 640x480"),
            std::string::npos);
  EXPECT_NE(ErrorOf("# c\na.png 1 2 0\na.png 3 481 0\n", 2, {640, 480}).find("c.vnl:3:"), std::string::npos);
  // Within the 1 px margin beyond the last pixel centre: kept.
  EXPECT_EQ(ErrorOf("a.png 639.9 479.9 0\na.png 640 480 0\n", 2, {640, 480}), "");
  // Unknown imager: not checked here (the caller re-reads with it).
  EXPECT_EQ(ErrorOf("a.png 1e6 2 0\na.png 3 4 0\n", 2, {0, 0}), "");
  // A missing corner's coordinates are not a position.
  EXPECT_EQ(ErrorOf("a.png 1 2 0\na.png 1e6 4 -\n", 2, {640, 480}), "");
}

TEST(CornersVnl, NonFiniteCoordinatesAreRefusedAtTheirLine) {
  for (const char* x : {"nan", "inf", "-inf", "1e309"}) {
    const std::string e = ErrorOf(std::string("a.png 1 2 0\na.png ") + x + " 4 0\n", 2, {640, 480});
    EXPECT_NE(e.find("c.vnl:2:"), std::string::npos) << x << ": " << e;
  }
}

TEST(CornersVnl, EmptyFileAndDirectoryAreNamedAsSuch) {
  EXPECT_EQ(ErrorOf("", 2, {}), "c.vnl: has no corner lines (empty, or comments only)");
  EXPECT_EQ(ErrorOf("# filename x y level\n\n", 2, {}), "c.vnl: has no corner lines (empty, or comments only)");
  const std::filesystem::path dir = std::filesystem::path(CALBENCH_BINARY_DIR) / "corners_vnl_dir.vnl";
  std::filesystem::create_directories(dir);
  try {
    ReadCornersVnlFile(dir.string(), 2, {});
    FAIL() << "a directory was read";
  } catch (const CornersFileError& e) {
    EXPECT_EQ(std::string(e.what()), dir.string() + ": is a directory; give the corners.vnl file itself");
  }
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
