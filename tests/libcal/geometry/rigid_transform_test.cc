#include "libcal/geometry/rigid_transform.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace calbench {
namespace {

Eigen::Vector3d RandomAxisAngle(std::mt19937_64& rng, double max_angle) {
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0, max_angle);
  Eigen::Vector3d axis(g(rng), g(rng), g(rng));
  return axis.normalized() * u(rng);
}

RigidTransform RandomTransform(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-200, 200);
  return RigidTransform::FromRotationVector(RandomAxisAngle(rng, 3.1),
                                            {u(rng), u(rng), u(rng)});
}

TEST(RigidTransform, ExpLogSO3RoundTripOverWholeRange) {
  std::mt19937_64 rng(1);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d w = RandomAxisAngle(rng, std::numbers::pi - 1e-6);
    EXPECT_LT((LogSO3(ExpSO3(w)) - w).norm(), 1e-12) << w.transpose();
  }
  // Tiny angles take the series branch.
  const Eigen::Vector3d tiny(1e-9, -2e-9, 3e-10);
  EXPECT_LT((LogSO3(ExpSO3(tiny)) - tiny).norm(), 1e-20);
}

TEST(RigidTransform, ExpSO3IsARotation) {
  std::mt19937_64 rng(2);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Matrix3d R = ExpSO3(RandomAxisAngle(rng, 3.0));
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
  }
}

TEST(RigidTransform, KnownRotationAboutZ) {
  const Eigen::Matrix3d R = ExpSO3(Eigen::Vector3d(0, 0, std::numbers::pi / 2));
  EXPECT_LT((R * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 1e-15);
}

TEST(RigidTransform, SE3ExpLogRoundTrip) {
  std::mt19937_64 rng(3);
  for (int i = 0; i < 500; ++i) {
    const RigidTransform T = RandomTransform(rng);
    const RigidTransform back = RigidTransform::Exp(T.Log());
    EXPECT_LT((back.matrix() - T.matrix()).norm(), 1e-12 * (1 + T.translation().norm()));
  }
}

TEST(RigidTransform, ComposeAndInverse) {
  std::mt19937_64 rng(4);
  const RigidTransform T_a_b = RandomTransform(rng), T_b_c = RandomTransform(rng);
  const Eigen::Vector3d p_c(1, 2, 3);
  EXPECT_LT(((T_a_b * T_b_c) * p_c - T_a_b * (T_b_c * p_c)).norm(), 1e-12);
  EXPECT_LT(((T_a_b * T_a_b.inverse()).matrix() - Eigen::Matrix4d::Identity()).norm(), 1e-12);
  EXPECT_LT((RigidTransform::FromMatrix(T_a_b.matrix()).matrix() - T_a_b.matrix()).norm(), 1e-15);
}

TEST(RigidTransform, AdjointCarriesTwists) {
  // T * Exp(xi) * T^-1 == Exp(Ad_T xi).
  std::mt19937_64 rng(5);
  const RigidTransform T = RandomTransform(rng);
  Vector6d xi;
  xi << 0.01, -0.02, 0.03, 0.5, -0.2, 0.1;
  const RigidTransform lhs = T * RigidTransform::Exp(xi) * T.inverse();
  const RigidTransform rhs = RigidTransform::Exp(T.Adjoint() * xi);
  EXPECT_LT((lhs.matrix() - rhs.matrix()).norm(), 1e-10);
}

TEST(RigidTransform, AverageOfPerturbedRotationsRecoversCentre) {
  std::mt19937_64 rng(6);
  const Eigen::Matrix3d centre = ExpSO3(Eigen::Vector3d(0.3, -1.2, 2.0));
  std::vector<Eigen::Matrix3d> rotations;
  // Symmetric perturbations: +w and -w average exactly to the centre.
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector3d w = RandomAxisAngle(rng, 0.3);
    rotations.push_back(centre * ExpSO3(w));
    rotations.push_back(centre * ExpSO3(-w));
  }
  EXPECT_LT(RotationAngleBetween(AverageRotations(rotations), centre), 1e-12);
}

TEST(RigidTransform, AverageRespectsWeights) {
  const Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d B = ExpSO3(Eigen::Vector3d(0, 0, 0.4));
  const std::vector<Eigen::Matrix3d> rotations{A, B};
  const std::vector<double> weights{3, 1};
  // The geodesic weighted mean of two rotations about one axis is at 1/4.
  const Eigen::Matrix3d mean = AverageRotations(rotations, weights);
  EXPECT_LT(RotationAngleBetween(mean, ExpSO3(Eigen::Vector3d(0, 0, 0.1))), 1e-12);
  EXPECT_THROW(AverageRotations({}), std::invalid_argument);
}

TEST(RigidTransform, CompareTransformsReportsAngleAndDistance) {
  const RigidTransform a = RigidTransform::FromRotationVector({0, 0.01, 0}, {1, 2, 3});
  const RigidTransform b({Eigen::Matrix3d::Identity()}, {1, 2, 7});
  const TransformError e = CompareTransforms(a, b);
  EXPECT_NEAR(e.rotation_rad, 0.01, 1e-15);
  EXPECT_NEAR(e.translation_mm, 4.0, 1e-15);
}

TEST(RigidTransform, ProjectToSO3FixesReflectionsAndScale) {
  Eigen::Matrix3d M = 2.0 * ExpSO3(Eigen::Vector3d(0.1, 0.2, 0.3));
  const Eigen::Matrix3d R = ProjectToSO3(M);
  EXPECT_LT(RotationAngleBetween(R, ExpSO3(Eigen::Vector3d(0.1, 0.2, 0.3))), 1e-12);
  EXPECT_NEAR(ProjectToSO3(-Eigen::Matrix3d::Identity()).determinant(), 1.0, 1e-12);
}

}  // namespace
}  // namespace calbench
