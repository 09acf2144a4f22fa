#include "libcal/geometry/registration.h"

#include <gtest/gtest.h>

#include <random>

namespace calbench {
namespace {

std::vector<Eigen::Vector3d> RandomCloud(std::mt19937_64& rng, int n) {
  std::uniform_real_distribution<double> u(-100, 100);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) pts.emplace_back(u(rng), u(rng), u(rng));
  return pts;
}

TEST(Registration, RecoversSimilarityFromNoiselessPoints) {
  std::mt19937_64 rng(1);
  const auto b = RandomCloud(rng, 20);
  const Similarity truth{2.5, RigidTransform::FromRotationVector({0.4, -2.0, 1.1}, {10, -5, 300})};
  std::vector<Eigen::Vector3d> a;
  for (const auto& p : b) a.push_back(truth * p);
  const auto s = RegisterSimilarity(b, a);
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->scale, 2.5, 1e-12);
  EXPECT_LT((s->T.matrix() - truth.T.matrix()).norm(), 1e-10);
}

TEST(Registration, NoisyPointsWithinNoiseJustifiedTolerance) {
  // 200 points spread over +-100 mm with sigma = 0.1 mm noise: the
  // translation error is about sigma / sqrt(N) = 0.007 mm and the rotation
  // error about sigma / (sqrt(N) * 58 mm rms radius) = 1.2e-4 rad. Assert 5x.
  std::mt19937_64 rng(2);
  std::normal_distribution<double> noise(0, 0.1);
  const auto b = RandomCloud(rng, 200);
  const RigidTransform truth = RigidTransform::FromRotationVector({-0.3, 0.2, 0.9}, {5, 6, 7});
  std::vector<Eigen::Vector3d> a;
  for (const auto& p : b) a.push_back(truth * p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  const auto T = RegisterRigid(b, a);
  ASSERT_TRUE(T);
  const TransformError e = CompareTransforms(*T, truth);
  EXPECT_LT(e.rotation_rad, 6e-4);
  EXPECT_LT(e.translation_mm, 0.05);
  EXPECT_NEAR(RegistrationRms(*T, b, a), 0.1 * std::sqrt(3.0), 0.03);
  const auto s = RegisterSimilarity(b, a);
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->scale, 1.0, 1e-3);
}

TEST(Registration, HandlesReflectionCaseWithProperRotation) {
  // Coplanar points: the SVD may suggest a reflection; the result must stay proper.
  std::vector<Eigen::Vector3d> b{{0, 0, 0}, {10, 0, 0}, {0, 10, 0}, {10, 10, 0}};
  const RigidTransform truth = RigidTransform::FromRotationVector({0, 0, 0.5}, {1, 1, 1});
  std::vector<Eigen::Vector3d> a;
  for (const auto& p : b) a.push_back(truth * p);
  const auto T = RegisterRigid(b, a);
  ASSERT_TRUE(T);
  EXPECT_NEAR(T->rotation().determinant(), 1.0, 1e-12);
  EXPECT_LT((T->matrix() - truth.matrix()).norm(), 1e-12);
}

TEST(Registration, RejectsDegenerateInput) {
  std::vector<Eigen::Vector3d> line{{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  EXPECT_FALSE(RegisterRigid(line, line));
  std::vector<Eigen::Vector3d> two{{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(RegisterRigid(two, two));
  std::vector<Eigen::Vector3d> three{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_THROW(RegisterRigid(three, two), std::invalid_argument);
}

}  // namespace
}  // namespace calbench
