#include "libcal/camera/lens_model.h"

#include <gtest/gtest.h>

namespace calbench {
namespace {

TEST(LensModel, PinholeProjectsAsTheTextbookSays) {
  const LensModel pinhole("LENSMODEL_PINHOLE", {1000, 900, 320, 240}, {640, 480});
  const Eigen::Vector2d q = pinhole.Project(Eigen::Vector3d(10, -20, 100));
  EXPECT_NEAR(q.x(), 320 + 1000 * 0.1, 1e-12);
  EXPECT_NEAR(q.y(), 240 - 900 * 0.2, 1e-12);
}

TEST(LensModel, UnprojectInvertsProjectForEveryModel) {
  const std::vector<LensModel> models{
      NeedlePaperCamera(),
      LensModel("LENSMODEL_OPENCV8",
                {800, 800, 640, 480, -0.3, 0.1, 0.001, -0.0005, -0.01, 0.05, 0.01, 0.0},
                {1280, 960}),
  };
  for (const LensModel& m : models) {
    for (double u : {5.0, 300.0, 640.5, 1100.0}) {
      for (double v : {3.0, 480.0, 900.0}) {
        const Eigen::Vector2d q(u, v);
        const Eigen::Vector3d dir = m.Unproject(q);
        EXPECT_NEAR(dir.norm(), 1.0, 1e-12);
        EXPECT_LT((m.Project(dir * 250.0) - q).norm(), 1e-6) << m.name() << " at " << u << "," << v;
      }
    }
  }
}

TEST(LensModel, JacobianMatchesFiniteDifferences) {
  const LensModel m = NeedlePaperCamera();
  const Eigen::Vector3d p(12, -7, 90);
  Eigen::Matrix<double, 2, 3> J;
  Eigen::MatrixXd Ji;
  m.Project(p, &J, &Ji);
  ASSERT_EQ(Ji.cols(), 9);
  for (int c = 0; c < 3; ++c) {
    Eigen::Vector3d dp = Eigen::Vector3d::Zero();
    dp(c) = 1e-5;
    const Eigen::Vector2d fd = (m.Project(p + dp) - m.Project(p - dp)) / 2e-5;
    EXPECT_LT((fd - J.col(c)).norm(), 1e-5);
  }
  // d q / d fx is the normalised, distorted x coordinate.
  EXPECT_GT(Ji(0, 0), 0);
  EXPECT_NEAR(Ji(1, 0), 0, 1e-12);
}

TEST(LensModel, RejectsUnknownNamesAndWrongIntrinsicCounts) {
  EXPECT_THROW(LensModel("LENSMODEL_NOPE", {1, 2, 3, 4}, {10, 10}), std::invalid_argument);
  EXPECT_THROW(LensModel("LENSMODEL_OPENCV5", {1, 2, 3, 4}, {10, 10}), std::invalid_argument);
  EXPECT_EQ(LensModel::NumIntrinsics("LENSMODEL_OPENCV8"), 12);
  EXPECT_EQ(LensModel::NumIntrinsics("LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=16_Ny=12_fov_x_deg=100"),
            4 + 2 * 16 * 12);
  EXPECT_TRUE(LensModel::IsValidName("LENSMODEL_CAHVOR"));
  EXPECT_FALSE(LensModel::IsValidName("LENSMODEL_SPLINED_STEREOGRAPHIC"));
}

}  // namespace
}  // namespace calbench
