#include "libcal/mirror/guidance.h"

#include <gtest/gtest.h>

#include <vector>

#include "tests/libcal/mirror/test_rig.h"

namespace calbench {
namespace {

using test::Deg;

Eigen::Vector3d Normal(double horizontal_deg, double vertical_deg) {
  return Eigen::Vector3d(std::tan(Deg(horizontal_deg)), std::tan(Deg(vertical_deg)), 1)
      .normalized();
}

TEST(AdviseNextMirrorPose, AsksForTheMissingSideAndStopsWhenSpread) {
  std::vector<Eigen::Vector3d> normals{Normal(-2, 10), Normal(-6, -10)};
  // Horizontal range -6..-2: the +x side (face turned left) is missing.
  MirrorPoseAdvice a = AdviseNextMirrorPose(normals, 3, Deg(15));
  EXPECT_FALSE(a.enough);
  EXPECT_NE(a.message.find("further left"), std::string::npos) << a.message;
  // Issue 9: the advice names the component it means ("tilt 8.7 deg ...
  // tilts so far -2..-2 deg" read as a contradiction), and so does the summary.
  EXPECT_NE(a.message.find("horizontal tilt of the mirror normal so far -6..-2 deg"),
            std::string::npos)
      << a.message;
  EXPECT_NE(a.spread.find("horizontal -6..-2 deg (range 4), vertical -10..10 deg (range 20)"),
            std::string::npos)
      << a.spread;
  normals.push_back(Normal(12, 0));
  a = AdviseNextMirrorPose(normals, 3, Deg(15));
  EXPECT_TRUE(a.enough) << a.message;
  EXPECT_NEAR(a.horizontal_spread_rad, Deg(18), 1e-9);
  // Vertical range missing: asks for up/down.
  const std::vector<Eigen::Vector3d> flat{Normal(-10, 1), Normal(10, 3), Normal(0, 2)};
  a = AdviseNextMirrorPose(flat, 3, Deg(15));
  EXPECT_FALSE(a.enough);
  EXPECT_NE(a.message.find("further down"), std::string::npos) << a.message;
}

}  // namespace
}  // namespace calbench
