#include "libcal/mirror/refinement.h"

#include <ceres/gradient_checker.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "libcal/mirror/cost_functions.h"
#include "libcal/mirror/simulation.h"
#include "tests/libcal/mirror/test_rig.h"

namespace calbench {
namespace {

using test::Deg;

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
  return v[v.size() / 2];
}

class RefinementTest : public ::testing::Test {
 protected:
  void SetUp() override {
    poses_ = GenerateMirrorPoses(setup_.lens, rig_, {.num_poses = 10, .seed = 5});
  }
  // Views with noise, the labelling scrambled by a detector-like rotation.
  std::vector<MirrorView> Views(MirrorSetup setup, std::uint64_t seed, double sigma_px) const {
    std::mt19937_64 rng(seed);
    std::vector<MirrorView> views;
    for (std::size_t i = 0; i < poses_.size(); ++i) {
      RawMirrorView raw = ProjectMirrorView(setup.lens, rig_, poses_[i], SlabModel::kRefraction,
                                            "image " + std::to_string(i));
      AddCornerNoise(sigma_px, rng, &raw);
      const ViewOutcome out = PrepareView(setup, raw);
      EXPECT_TRUE(out.view) << out.message;
      if (out.view) views.push_back(*out.view);
    }
    return views;
  }
  MirrorRig rig_ = test::StandardRig();
  MirrorSetup setup_ = test::SetupFor(rig_);
  std::vector<RigidTransform> poses_;
};

TEST_F(RefinementTest, ReflectedCornerJacobianMatchesNumericDifferentiation) {
  const LensModel lens = NeedlePaperCamera();
  auto cost = MakeReflectedCornerCost(&lens, {10, 20, 0}, rig_.mirror, SlabModel::kRefraction,
                                      {900, 600});
  const RigidTransform T_cm = poses_[0] * rig_.T_mirror_mirrorboard();
  std::array<double, 6> a, b;
  const Eigen::Vector3d ra = rig_.T_camera_transducerboard.rotation_vector(),
                        rb = T_cm.rotation_vector();
  for (int i = 0; i < 3; ++i) {
    a[std::size_t(i)] = ra[i], a[std::size_t(i + 3)] = rig_.T_camera_transducerboard.translation()[i];
    b[std::size_t(i)] = rb[i], b[std::size_t(i + 3)] = T_cm.translation()[i];
  }
  const std::vector<const ceres::Manifold*> manifolds(2, nullptr);
  ceres::NumericDiffOptions numeric;
  ceres::GradientChecker checker(cost.get(), &manifolds, numeric);
  ceres::GradientChecker::ProbeResults results;
  const double* params[2] = {a.data(), b.data()};
  EXPECT_TRUE(checker.Probe(params, 1e-6, &results)) << results.error_log;
}

TEST_F(RefinementTest, ErrorIsConsistentWithTheCovarianceOverSeeds) {
  std::vector<double> mm, deg, chi2;
  int consistent = 0;
  const int seeds = 30;
  for (int seed = 0; seed < seeds; ++seed) {
    const auto views = Views(setup_, std::uint64_t(seed), 0.1);
    const MirrorCalibration cal =
        RefineMirrorCalibration(setup_, views, {.leave_one_out = false});
    const Vector6d e = PoseError(cal.T_camera_transducerboard, rig_.T_camera_transducerboard);
    chi2.push_back(Mahalanobis2(e, cal.covariance));
    consistent += chi2.back() < 16.81 ? 1 : 0;  // chi^2_6 at 99 %
    mm.push_back(e.tail<3>().norm());
    deg.push_back(e.head<3>().norm() * 180 / 3.141592653589793);
  }
  EXPECT_GE(consistent, 27) << "median chi2 " << Median(chi2);
  EXPECT_LT(Median(mm), 0.4);
  EXPECT_LT(Median(deg), 0.2);
  // A covariance scaled 100x too large would pass the chi^2 count: the
  // median chi^2 must also be near its expectation (6; median ~5.3).
  EXPECT_GT(Median(chi2), 1.5);
}

TEST_F(RefinementTest, ReportsResidualsProbeAndLeaveOneOut) {
  const auto views = Views(setup_, 99, 0.1);
  const MirrorCalibration cal = RefineMirrorCalibration(setup_, views);
  EXPECT_TRUE(cal.converged);
  EXPECT_NEAR(cal.residual_sigma_px, 0.1, 0.02);
  EXPECT_EQ(cal.direct.count, 350);
  EXPECT_EQ(cal.reflected.count, 160);
  EXPECT_GT(cal.ProbeSigmaMm(), 0);
  EXPECT_LT(cal.ProbeSigmaMm(), 0.5);
  ASSERT_EQ(cal.leave_one_out.size(), views.size());
  for (const auto& l : cal.leave_one_out) EXPECT_LT(l.change.translation_mm, 0.5) << l.omitted;
}

// The same data solved with the slab simplified is biased along the
// mirror normal: ignoring the glass puts every reflecting plane
// delta ~ 1.3 mm too near, the mirrored board ~2.6 mm too near the mirror.
TEST_F(RefinementTest, IgnoringOrMismodellingTheGlassBiasesTheResult) {
  Eigen::Vector3d mean_normal = Eigen::Vector3d::Zero();
  for (const auto& T : poses_) mean_normal -= T.rotation().col(2);
  mean_normal.normalize();
  for (SlabModel slab : {SlabModel::kIgnored, SlabModel::kGlassThickness}) {
    MirrorSetup wrong = setup_;
    wrong.slab = slab;
    const auto views = Views(wrong, 7, 0.1);
    const MirrorCalibration cal = RefineMirrorCalibration(wrong, views, {.leave_one_out = false});
    const Vector6d e = PoseError(cal.T_camera_transducerboard, rig_.T_camera_transducerboard);
    const double along_normal = e.tail<3>().dot(mean_normal);
    if (slab == SlabModel::kIgnored) {
      EXPECT_LT(along_normal, -1.0) << e.transpose();  // board pulled towards the camera
    } else {
      EXPECT_GT(along_normal, 0.5) << e.transpose();  // t_g > t_g/n_g: pushed away
    }
    EXPECT_GT(Mahalanobis2(e, cal.covariance), 100.0) << SlabModelName(slab);
  }
}

// The document's twist xi (T_true = Exp(xi) T) against the solver's
// [omega; dt]: xi = A [omega; dt] to first order, A from ToLeftTwistCovariance.
TEST(ToLeftTwistCovariance, MapsOmegaDtToTheExpTwist) {
  const RigidTransform T = RigidTransform::FromRotationVector({0.3, -0.2, 1.1}, {40, -25, 120});
  Vector6d d;
  d << 1e-6, -2e-6, 1.5e-6, 3e-5, -1e-5, 2e-5;
  const RigidTransform perturbed(ExpSO3(d.head<3>()) * T.rotation(), T.translation() + d.tail<3>());
  const Vector6d xi = (perturbed * T.inverse()).Log();
  // With C = d d^T the mapped covariance is (A d)(A d)^T; compare A d = xi.
  const Matrix6d C = ToLeftTwistCovariance(d * d.transpose(), T.translation());
  const Vector6d Ad = C.col(0) / d(0);
  // Equal up to second-order terms (|omega| |v| ~ 1e-10).
  EXPECT_LT((Ad - xi).norm(), 1e-6 * xi.norm()) << Ad.transpose() << "\n" << xi.transpose();
  EXPECT_GT((xi - d).norm(), 1e-4);  // the conversion is not the identity here
}

// Issue 9: a mirror fixture with board_thickness / glass_thickness 9.2e18 made
// Ceres fail; the refinement used its result anyway and the covariance step
// crashed in Eigen's SVD. A failed or non-finite solve must be refused with
// a message, never used and never crash.
TEST_F(RefinementTest, RefusesAFailedSolveInsteadOfUsingIt) {
  MirrorSetup absurd = setup_;
  absurd.mirror.board_thickness_mm = 9.2e18;
  absurd.mirror.glass_thickness_mm = 9.2e18;
  // As cal-mirror runs it: the closed form and the refinement both with the
  // fixture's absurd mirror.
  std::vector<MirrorView> views;
  for (std::size_t i = 0; i < poses_.size(); ++i) {
    const RawMirrorView raw = ProjectMirrorView(setup_.lens, rig_, poses_[i], SlabModel::kRefraction,
                                                "image " + std::to_string(i));
    const ViewOutcome out = PrepareView(absurd, raw);
    if (out.view) views.push_back(*out.view);
  }
  ASSERT_GE(int(views.size()), absurd.min_images);
  try {
    RefineMirrorCalibration(absurd, views);
    FAIL() << "an absurd mirror gave a calibration";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("failed"), std::string::npos) << e.what();
  }
}

TEST_F(RefinementTest, RefusesTooFewImages) {
  auto views = Views(setup_, 1, 0.1);
  views.resize(2);
  EXPECT_THROW(RefineMirrorCalibration(setup_, views), std::invalid_argument);
}

}  // namespace
}  // namespace calbench
