#include "libcal/geometry/homography.h"

#include <gtest/gtest.h>

#include <vector>

namespace calbench {
namespace {

Eigen::Matrix3d Perspective() {
  Eigen::Matrix3d H;
  H << 900, 40, 620, -25, 880, 470, 0.0004, -0.0002, 1;
  return H;
}

std::vector<Eigen::Vector2d> Grid(int n, double spacing) {
  std::vector<Eigen::Vector2d> out;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) out.emplace_back(x * spacing, y * spacing);
  return out;
}

TEST(FitHomography, RecoversAPerspectiveMapFromFourAndFromManyPoints) {
  const Eigen::Matrix3d truth = Perspective();
  for (int n : {2, 7}) {
    const std::vector<Eigen::Vector2d> plane = Grid(n, 0.3);
    std::vector<Eigen::Vector2d> pixels;
    for (const auto& p : plane) pixels.push_back(ApplyHomography(truth, p));
    const auto H = FitHomography(plane, pixels);
    ASSERT_TRUE(H);
    for (const auto& p : Grid(9, 0.25)) {  // also between and beyond the fitted points
      EXPECT_LT((ApplyHomography(*H, p) - ApplyHomography(truth, p)).norm(), 1e-6) << n;
    }
  }
}

TEST(FitHomography, RefusesTooFewCollinearOrMismatchedPoints) {
  const std::vector<Eigen::Vector2d> three = {{0, 0}, {1, 0}, {0, 1}};
  EXPECT_FALSE(FitHomography(three, three));
  const std::vector<Eigen::Vector2d> line = {{0, 0}, {1, 1}, {2, 2}, {3, 3}, {4, 4}};
  EXPECT_FALSE(FitHomography(line, line));
  const std::vector<Eigen::Vector2d> four = Grid(2, 1);
  EXPECT_FALSE(FitHomography(four, line));
}

}  // namespace
}  // namespace calbench
