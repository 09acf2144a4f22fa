#include "libcal/geometry/plane.h"

#include <gtest/gtest.h>

#include <random>

namespace calbench {
namespace {

TEST(Plane, ReflectionOfReflectedPointIsThePoint) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0, 100);
  for (int i = 0; i < 200; ++i) {
    const Plane plane = Plane::FromNormalOffset({g(rng), g(rng), g(rng)}, g(rng));
    const Eigen::Vector3d X(g(rng), g(rng), g(rng));
    EXPECT_LT((ReflectPoint(plane, ReflectPoint(plane, X)) - X).norm(), 1e-12);
  }
}

TEST(Plane, ReflectionMatrixIsAnInvolutionWithDeterminantMinusOne) {
  const Eigen::Vector3d n = Eigen::Vector3d(1, 2, -2).normalized();
  const Eigen::Matrix3d S = ReflectionMatrix(n);
  EXPECT_NEAR(S.determinant(), -1.0, 1e-15);
  EXPECT_LT((S * S - Eigen::Matrix3d::Identity()).norm(), 1e-15);
  EXPECT_LT((S * n + n).norm(), 1e-15);
  const Eigen::Vector3d in_plane = n.cross(Eigen::Vector3d::UnitX());
  EXPECT_LT((S * in_plane - in_plane).norm(), 1e-15);
}

TEST(Plane, KnownMirrorImage) {
  // The mirror z = 100 maps the origin to (0, 0, 200) and keeps its points.
  const Plane mirror{Eigen::Vector3d::UnitZ(), 100};
  EXPECT_LT((ReflectPoint(mirror, {0, 0, 0}) - Eigen::Vector3d(0, 0, 200)).norm(), 1e-15);
  EXPECT_LT((ReflectPoint(mirror, {5, -3, 100}) - Eigen::Vector3d(5, -3, 100)).norm(), 1e-15);
  const Eigen::Matrix4d H = ReflectionHomogeneous(mirror);
  EXPECT_LT((H * H - Eigen::Matrix4d::Identity()).norm(), 1e-13);
}

TEST(Plane, FromFrameXYAndFacingOrigin) {
  const RigidTransform T_cam_board = RigidTransform::FromRotationVector({0.2, 0, 0}, {0, 0, 300});
  const Plane p = Plane::FromFrameXY(T_cam_board);
  EXPECT_NEAR(p.SignedDistance(T_cam_board * Eigen::Vector3d(30, 40, 0)), 0, 1e-12);
  const Plane flipped{-p.normal, -p.offset};
  EXPECT_GT(flipped.FacingOrigin().offset, 0);
  EXPECT_THROW(Plane::FromNormalOffset(Eigen::Vector3d::Zero(), 1), std::invalid_argument);
}

TEST(Plane, IntersectRay) {
  const Plane plane{Eigen::Vector3d::UnitZ(), 50};
  double s = 0;
  ASSERT_TRUE(IntersectRay(plane, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0.6, 0.8), &s));
  EXPECT_NEAR(s, 62.5, 1e-12);
  EXPECT_FALSE(IntersectRay(plane, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, -1), &s));
  EXPECT_FALSE(IntersectRay(plane, Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 0, 0), &s));
}

}  // namespace
}  // namespace calbench
