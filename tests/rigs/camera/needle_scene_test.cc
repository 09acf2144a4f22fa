// The simulated needle and cluttered background: band layout, the truth
// (axis points, the visible centreline points) against geometry, and a
// small rendering against the shading model.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "rigs/camera/scene.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench {
namespace {

LensModel SmallPinhole() { return LensModel("LENSMODEL_PINHOLE", {400, 400, 99.5, 74.5}, {200, 150}); }

TEST(NeedleScene, BandsEveryCentimetreByDefault) {
  const Needle n;
  const std::vector<double> edges = n.EdgePositionsMm();
  ASSERT_EQ(edges.size(), 18u);
  for (std::size_t i = 0; i < edges.size(); ++i) EXPECT_DOUBLE_EQ(edges[i], 10.0 * double(i + 1));
  EXPECT_TRUE(n.IsBlackAt(15));
  EXPECT_FALSE(n.IsBlackAt(25));
  EXPECT_FALSE(n.IsBlackAt(5));
  Needle narrow;
  narrow.band_width_mm = 3, narrow.band_pitch_mm = 10, narrow.num_bands = 2;
  EXPECT_EQ(narrow.EdgePositionsMm(), (std::vector<double>{10, 13, 20, 23}));
}

TEST(NeedleScene, NeedleThroughPutsTheAxisThroughThePoint) {
  const Eigen::Vector3d p(3, -2, 30);
  const Needle n = NeedleThrough(p, 1.0, 0.3, 25);
  EXPECT_NEAR(n.direction_camera.norm(), 1, 1e-12);
  EXPECT_NEAR(std::acos(n.direction_camera.z()), 1.0, 1e-12);
  EXPECT_NEAR((n.tip_camera + 25 * n.direction_camera - p).norm(), 0, 1e-12);
}

// The visible point of each edge circle: radius r from the axis point,
// perpendicular to the axis, in the plane of the axis and the camera
// centre (so it projects onto the image of the axis), towards the camera.
TEST(NeedleScene, TruthFrontPointsLieOnTheImageOfTheAxis) {
  SimulatedCamera cam("pinhole", SmallPinhole());
  Scene scene;
  scene.AddNeedle(NeedleThrough({0, 0, 40}, 1.2, 0.2, 15));
  cam.SetScene(scene);
  const TrueNeedleView t = cam.TrueNeedle(0);
  const Needle& n = scene.needles[0];
  ASSERT_EQ(t.edges.size(), n.EdgePositionsMm().size());
  const Eigen::Vector3d plane_normal = t.axis.point.cross(t.axis.direction).normalized();
  const Eigen::Vector2d a0 = cam.model().Project(t.axis.point);
  const Eigen::Vector2d a1 = cam.model().Project(t.axis.point + 10 * t.axis.direction);
  const Eigen::Vector2d u = (a1 - a0).normalized();
  int visible = 0;
  for (const NeedleEdgeView& e : t.edges) {
    const Eigen::Vector3d r = e.front_point_camera - e.axis_point_camera;
    EXPECT_NEAR(r.norm(), n.radius_mm(), 1e-9);
    EXPECT_NEAR(r.dot(t.axis.direction), 0, 1e-9);
    EXPECT_NEAR(r.dot(plane_normal), 0, 1e-9);
    EXPECT_LT(e.front_point_camera.norm(), e.axis_point_camera.norm());
    const Eigen::Vector2d d = e.centreline_pixel - a0;
    EXPECT_NEAR(d.x() * u.y() - d.y() * u.x(), 0, 1e-6);
    EXPECT_EQ(e.to_black, n.IsBlackAt(e.axial_mm + 0.5));
    visible += e.visible;
  }
  EXPECT_GE(visible, 2);
}

// Rendered grey levels follow the shading: black paint dark, bare steel
// brighter, the clutter plane its albedo where the needle is not.
TEST(NeedleScene, RendersBandsOverClutter) {
  RenderOptions o;
  o.samples_per_axis = 2;
  o.blur_sigma_px = 0;
  o.vignetting_cos_power = 0;
  SimulatedCamera cam("pinhole", SmallPinhole(), o);
  Scene scene;
  const ClutterPlane plane =
      RandomClutterPlane(RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 100)),
                         {-60, -60, 60, 60}, 0, 7);
  scene.AddClutter(plane);
  Needle n = NeedleThrough({0, 0, 40}, M_PI / 2, 0, 15);  // across the view
  n.diameter_mm = 3;
  scene.AddNeedle(n);
  cam.SetScene(scene);
  const ImageF32 img = cam.RenderIrradiance();
  auto grey_at = [&](double axial) {
    const Eigen::Vector2d q = cam.model().Project(n.tip_camera + axial * n.direction_camera);
    return img.at(int(std::lround(q.x())), int(std::lround(q.y())));
  };
  const double black = grey_at(15), bare = grey_at(5);
  EXPECT_LT(black, 0.1 * o.illumination);
  EXPECT_GT(bare, 2 * black);
  // A background pixel far from the needle (row 5): the plane's albedo.
  const Eigen::Vector3d ray = cam.model().Unproject(Eigen::Vector2d(100, 5));
  const Eigen::Vector3d hit = ray * (100 / ray.z());
  EXPECT_NEAR(img.at(100, 5), o.illumination * plane.AlbedoAt(hit.x(), hit.y()), 2.0);
}

TEST(NeedleScene, ClutterIsDeterministicPerSeedAndValidated) {
  const RigidTransform T(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 100));
  const ClutterPlane a = RandomClutterPlane(T, {-50, -50, 50, 50}, 20, 3);
  const ClutterPlane b = RandomClutterPlane(T, {-50, -50, 50, 50}, 20, 3);
  const ClutterPlane c = RandomClutterPlane(T, {-50, -50, 50, 50}, 20, 4);
  ASSERT_EQ(a.shapes.size(), 20u);
  int differ = 0;
  for (double x = -45; x < 45; x += 7) {
    for (double y = -45; y < 45; y += 7) {
      EXPECT_EQ(a.AlbedoAt(x, y), b.AlbedoAt(x, y));
      differ += a.AlbedoAt(x, y) != c.AlbedoAt(x, y);
      EXPECT_GE(a.AlbedoAt(x, y), 0.02);
      EXPECT_LE(a.AlbedoAt(x, y), 0.98);
    }
  }
  EXPECT_GT(differ, 50);
  Scene bad;
  Needle n;
  n.diameter_mm = 0;
  bad.AddNeedle(n);
  EXPECT_THROW(ValidateScene(bad), std::invalid_argument);
}

}  // namespace
}  // namespace calbench
