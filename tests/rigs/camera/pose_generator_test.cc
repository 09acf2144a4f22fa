// Pose generator: coverage of the image, tilt range, visibility, determinism.
#include "rigs/camera/pose_generator.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "tests/rigs/camera/test_util.h"

namespace calbench {
namespace {

using test::Deg;

const ChessboardPattern kBoard{10, 7, 30.0, 30.0};

struct Coverage {
  std::array<bool, 4> quadrant_corners{};  // a corner seen in each outer image corner region
  double max_tilt = 0;
  int fully_visible = 0;
  int partly_visible = 0;
};

Coverage Measure(const LensModel& cam, const TargetPattern& pattern,
                 const std::vector<RigidTransform>& poses) {
  Coverage c;
  const ImagerSize im = cam.imager();
  for (const RigidTransform& T : poses) {
    c.max_tilt = std::max(c.max_tilt, TiltAngle(T));
    int inside = 0;
    const auto corners = CornerPoints(pattern);
    for (const Eigen::Vector3d& p : corners) {
      const Eigen::Vector3d pc = T * p;
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d q = cam.Project(pc);
      const bool in = q.x() >= 0 && q.y() >= 0 && q.x() <= im.width - 1 && q.y() <= im.height - 1;
      inside += in;
      if (!in) continue;
      // Outer fifth of the image in both directions = an image corner.
      const bool left = q.x() < 0.2 * im.width, right = q.x() > 0.8 * im.width;
      const bool top = q.y() < 0.2 * im.height, bottom = q.y() > 0.8 * im.height;
      if (left && top) c.quadrant_corners[0] = true;
      if (right && top) c.quadrant_corners[1] = true;
      if (right && bottom) c.quadrant_corners[2] = true;
      if (left && bottom) c.quadrant_corners[3] = true;
    }
    c.fully_visible += inside == int(corners.size());
    c.partly_visible += inside > 0 && inside < int(corners.size());
  }
  return c;
}

TEST(PoseGenerator, FullViewsCoverTheImageCornersWithStrongTilts) {
  const LensModel cam = NeedlePaperCamera();
  PoseGeneratorOptions o;
  o.num_poses = 18;
  for (std::uint64_t seed = 0; seed < 10; ++seed) {  // robust, not one lucky seed
    o.seed = seed;
    const auto poses = GeneratePoses(cam, kBoard, o);
    ASSERT_EQ(poses.size(), 18u);
    const Coverage c = Measure(cam, kBoard, poses);
    for (bool hit : c.quadrant_corners) EXPECT_TRUE(hit) << "seed " << seed;
    EXPECT_GE(c.max_tilt, Deg(35)) << "seed " << seed;
    EXPECT_LE(c.max_tilt, Deg(45) * std::sqrt(2.0) + 1e-9);
    EXPECT_EQ(c.fully_visible, 18) << "seed " << seed;
  }
}

TEST(PoseGenerator, TiltsReachBothInPlaneAxes) {
  PoseGeneratorOptions o;
  o.seed = 5;
  double max_about_x = 0, max_about_y = 0;
  for (const RigidTransform& T : GeneratePoses(NeedlePaperCamera(), kBoard, o)) {
    const Eigen::Vector3d n = T.rotation().col(2);  // board normal, camera frame
    max_about_x = std::max(max_about_x, std::abs(std::atan2(n.y(), n.z())));
    max_about_y = std::max(max_about_y, std::abs(std::atan2(n.x(), n.z())));
  }
  EXPECT_GE(max_about_x, Deg(30));
  EXPECT_GE(max_about_y, Deg(30));
}

TEST(PoseGenerator, DeterministicForASeed) {
  PoseGeneratorOptions o;
  o.seed = 3;
  const auto a = GeneratePoses(NeedlePaperCamera(), kBoard, o);
  const auto b = GeneratePoses(NeedlePaperCamera(), kBoard, o);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(a[i].matrix() == b[i].matrix());
  o.seed = 4;
  const auto c = GeneratePoses(NeedlePaperCamera(), kBoard, o);
  EXPECT_FALSE(a[0].matrix() == c[0].matrix());
}

TEST(PoseGenerator, AprilGridPartialViewsAThirdOutsideAndReadableFromTheFront) {
  const AprilGridPattern grid{6, 6, 30.0, 0.3, 0};
  PoseGeneratorOptions o;
  o.num_poses = 12;
  o.require_full_view = false;
  const LensModel cam = NeedlePaperCamera();
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    o.seed = seed;
    const auto poses = GeneratePoses(cam, grid, o);
    const Coverage c = Measure(cam, grid, poses);
    EXPECT_EQ(c.partly_visible, 4) << "seed " << seed;
    EXPECT_EQ(c.fully_visible, 8) << "seed " << seed;
    // The camera sits on the grid's +z (printed) side.
    for (const RigidTransform& T : poses) EXPECT_GT(T.inverse().translation().z(), 0);
  }
}

}  // namespace
}  // namespace calbench
