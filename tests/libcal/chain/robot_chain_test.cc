#include "libcal/chain/robot_chain.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "libcal/camera/opencv_api.h"
#include "libcal/chain/statistics.h"
#include "tests/libcal/chain/chain_sim.h"

namespace calbench::chain {
namespace {

using test::ChainSimOptions;
using test::SimulateChain;

// The error of an estimate of T_robot_image as a left twist (the
// covariance's convention): T_true = Exp(xi) T_est.
Vector6d LeftError(const RigidTransform& estimate, const RigidTransform& truth) {
  return (truth * estimate.inverse()).Log();
}

ChainSimOptions Noiseless() {
  ChainSimOptions o;
  o.samples = 40;
  o.noise.position.setZero();
  o.noise.rotation.setZero();
  o.repeatability = 0;
  return o;
}

TEST(RobotChain, BothSolversRecoverTheTruthExactlyWithoutNoise) {
  const test::ChainTruth t = SimulateChain(Noiseless());
  const ChainSolution two = SolveTwoStep(t.samples, t.T_wrist_marker);
  const ChainSolution joint = SolveJoint(t.samples);
  for (const ChainSolution* s : {&two, &joint}) {
    const TransformError e = CompareTransforms(s->T_robot_image, t.T_robot_image);
    EXPECT_LT(e.translation_mm, 1e-6) << s->method;
    EXPECT_LT(e.rotation_rad, 1e-8) << s->method;
    const TransformError m = CompareTransforms(s->T_wrist_marker, t.T_wrist_marker);
    EXPECT_LT(m.translation_mm, 1e-6) << s->method;
    EXPECT_LT(m.rotation_rad, 1e-8) << s->method;
    EXPECT_LT(TabulateChainErrors(ChainErrors(t.samples, *s)).max_position_error, 1e-6);
  }
}

TEST(RobotChain, OpenCvSeedMapsTheConventionsOfAxEqualsZb) {
  // The wrapper's naming (A = T_R_W, X = T_W_M, Z = T_R_im, B = T_im_M):
  // both of OpenCV's methods recover the truth from noiseless pairs.
  const test::ChainTruth t = SimulateChain(Noiseless());
  std::vector<RigidTransform> A, B;
  for (const RobotChainSample& s : t.samples) A.push_back(s.T_robot_wrist), B.push_back(s.T_image_marker);
  for (RobotWorldHandEyeMethod m : {RobotWorldHandEyeMethod::kShah, RobotWorldHandEyeMethod::kLi}) {
    const RobotWorldHandEye r = CalibrateRobotWorldHandEyeOpenCv(A, B, m);
    EXPECT_LT(CompareTransforms(r.X, t.T_wrist_marker).translation_mm, 1e-3);
    EXPECT_LT(CompareTransforms(r.Z, t.T_robot_image).translation_mm, 1e-3);
    EXPECT_LT(CompareTransforms(r.Z, t.T_robot_image).rotation_rad, 1e-6);
  }
  EXPECT_THROW(CalibrateRobotWorldHandEyeOpenCv(std::span(A).first(2), std::span(B).first(2),
                                                RobotWorldHandEyeMethod::kShah),
               OpenCvError);
}

TEST(RobotChain, TwoStepRefinesTheRollSoThetaHasZeroMean) {
  const test::ChainTruth t = SimulateChain(Noiseless());
  // The mount's nominal roll off by 0.1 rad: the paper's refinement finds it.
  const RigidTransform nominal =
      t.T_wrist_marker * RigidTransform(ExpSO3({0, 0, 0.1}), Eigen::Vector3d::Zero());
  const ChainSolution s = SolveTwoStep(t.samples, nominal);
  EXPECT_LT(CompareTransforms(s.T_wrist_marker, t.T_wrist_marker).rotation_rad, 1e-8);
  EXPECT_NEAR(TabulateChainErrors(ChainErrors(t.samples, s)).mean_theta, 0, 1e-12);
}

// 240 poses with the paper's tracker noise; the mount's nominal value has
// a caliper error (0.8 mm, 1.5 deg) that the paper's method must trust.
class NoisyChain : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    truth_ = new test::ChainTruth(SimulateChain(ChainSimOptions{}));
    const RigidTransform caliper =
        RigidTransform::FromRotationVector({0.02, -0.015, 0.0}, {0.5, -0.4, 0.5});
    two_ = new ChainSolution(SolveTwoStep(truth_->samples, truth_->T_wrist_marker * caliper));
    joint_ = new ChainSolution(SolveJoint(truth_->samples));
  }
  static void TearDownTestSuite() {
    delete truth_;
    delete two_;
    delete joint_;
  }
  static test::ChainTruth* truth_;
  static ChainSolution *two_, *joint_;
};
test::ChainTruth* NoisyChain::truth_ = nullptr;
ChainSolution* NoisyChain::two_ = nullptr;
ChainSolution* NoisyChain::joint_ = nullptr;

TEST_F(NoisyChain, JointEstimateOfTheProbeIsWithinThreeSigmaOfItsCovariance) {
  ASSERT_TRUE(joint_->cov_robot_image);
  const Matrix6d cov = joint_->cov_robot_image->matrix;
  EXPECT_EQ(joint_->cov_robot_image->side, PerturbationSide::kLeft);
  const Vector6d xi = LeftError(joint_->T_robot_image, truth_->T_robot_image);
  for (int k = 0; k < 6; ++k) EXPECT_LT(std::abs(xi[k]), 3 * std::sqrt(cov(k, k))) << "component " << k;
  // Jointly: chi-square with 6 dof, 99.73 % (the 3-sigma probability).
  EXPECT_LT(xi.dot(cov.ldlt().solve(xi)), 20.06);
  // And the covariance is not vacuous: 240 samples of 0.6 mm noise give a
  // translation sigma of tenths of a millimetre (mostly the rotation
  // sigma, ~0.7 mrad, times the probe's ~400 mm distance from the base).
  for (int k = 3; k < 6; ++k) {
    EXPECT_LT(std::sqrt(cov(k, k)), 0.6);
    EXPECT_GT(std::sqrt(cov(k, k)), 0.02);
  }
}

TEST_F(NoisyChain, JointSolveIsAtLeastAsAccurateAsTheTwoStepMethod) {
  const TransformError j = CompareTransforms(joint_->T_robot_image, truth_->T_robot_image);
  const TransformError p = CompareTransforms(two_->T_robot_image, truth_->T_robot_image);
  EXPECT_LE(j.translation_mm, p.translation_mm);
  EXPECT_LE(j.rotation_rad, p.rotation_rad);
  // The chain errors themselves: the joint solve's are closer to the
  // injected noise (the two-step method leaves the caliper error in them).
  const ChainTable tj = TabulateChainErrors(ChainErrors(truth_->samples, *joint_));
  const ChainTable tp = TabulateChainErrors(ChainErrors(truth_->samples, *two_));
  EXPECT_LT(tj.rms_position_error, tp.rms_position_error);
}

TEST_F(NoisyChain, TableOneAgreesWithTheInjectedNoiseWithinTwentyPercent) {
  const ChainTable t = TabulateChainErrors(ChainErrors(truth_->samples, *joint_));
  // The known error distribution: the injected noise itself (the robot's
  // 0.05 mm repeatability is negligible beside it).
  std::vector<double> norm, x, y, z, phi, psi, theta;
  for (size_t i = 0; i < truth_->samples.size(); ++i) {
    const Eigen::Vector3d p = truth_->injected_position[i], w = truth_->injected_rotation[i];
    norm.push_back(p.norm()), x.push_back(p.x()), y.push_back(p.y()), z.push_back(p.z());
    phi.push_back(w.x()), psi.push_back(w.y()), theta.push_back(w.z());
  }
  const auto near = [](double reported, double known, const char* what) {
    EXPECT_NEAR(reported, known, 0.2 * known) << what;
  };
  near(t.mean_position_error, Mean(norm), "mean position error");
  near(t.std_position.x(), SampleStd(x), "std x");
  near(t.std_position.y(), SampleStd(y), "std y");
  near(t.std_position.z(), SampleStd(z), "std z");
  near(t.std_theta, SampleStd(theta), "std theta");
  near(t.std_phi, SampleStd(phi), "std phi");
  near(t.std_psi, SampleStd(psi), "std psi");
  near(t.rms_position_error, Summarize(norm).rms, "RMS");
  near(t.p95_position_error, Percentile(norm, 95), "95th percentile");
  // And against the paper's figures the noise was drawn from.
  near(t.std_position.y(), 0.6, "std y vs paper");
  near(t.std_theta, 0.075, "std theta vs paper");
}

TEST_F(NoisyChain, HeldOutPosesAreAsWellExplainedAsTheFittedOnes) {
  const CrossValidation cv = CrossValidateJoint(truth_->samples, 5);
  ASSERT_EQ(cv.results.size(), 5u);
  const ChainTable fitted = TabulateChainErrors(ChainErrors(truth_->samples, *joint_));
  // 228 fitted parameters-worth of data per fold: held-out RMS exceeds the
  // in-sample RMS by a few percent at most, never falls far below it.
  EXPECT_GT(cv.rms_position_error, 0.95 * fitted.rms_position_error);
  EXPECT_LT(cv.rms_position_error, 1.15 * fitted.rms_position_error);
  for (const FoldResult& f : cv.results) EXPECT_EQ(f.train + f.test, int(truth_->samples.size()));
}

// The volume tracker's errors are not the Gauss-Newton covariance's
// i.i.d. Gaussian: their size differs from pose to pose (log-normal scale,
// spread 0.6: heavy-tailed overall) and a repeated visit's cycles repeat
// one error. On such data the reported (jackknife) covariance must still
// cover the truth at its stated level: over 20 simulated benches of the
// robot-chain bench's size (24 poses + 3 visits x 4 cycles: 27 independent
// poses), the squared Mahalanobis distance of T_robot_image is within the
// 95 % quantile of its distribution (Hotelling's T^2 for the jackknife's
// 26 dof) in >= 80 % of them (binomial: 19 expected, 16 is 3.1 sigma
// below). The Gauss-Newton covariance on the same data, at its own (chi-
// square) 95 % quantile, covers far fewer (measured over 30: 10, against
// the jackknife's 29): a covariance that counts the cycles as independent
// and whitens every pose alike fails this test.
TEST(RobotChain, JackknifeCovarianceCoversTheTruthUnderPoseDependentErrors) {
  int jackknife_in = 0, gauss_newton_in = 0, trials = 0;
  for (unsigned seed = 1; seed <= 20; ++seed) {
    ChainSimOptions o;
    o.samples = 24, o.visits = 3, o.cycles = 4, o.seed = seed;
    o.scale_spread = 0.6, o.visit_errors_repeat = true;
    const test::ChainTruth t = SimulateChain(o);
    const ChainSolution j = SolveJoint(t.samples);
    JointSolveOptions gn_options;
    gn_options.jackknife = false;
    const ChainSolution gn = SolveJoint(t.samples, gn_options);
    ASSERT_EQ(j.covariance_method, "jackknife");
    ASSERT_EQ(j.covariance_units, 27);
    ASSERT_EQ(gn.covariance_method, "gauss-newton");
    ASSERT_TRUE(j.cov_robot_image && gn.cov_robot_image);
    const auto d2 = [&](const ChainSolution& s) {
      const Vector6d xi = LeftError(s.T_robot_image, t.T_robot_image);
      return xi.dot(s.cov_robot_image->matrix.ldlt().solve(xi));
    };
    jackknife_in += d2(j) < HotellingT2Quantile(6, j.covariance_units, 0.95);
    gauss_newton_in += d2(gn) < ChiSquareQuantile(6, 0.95);
    ++trials;
  }
  RecordProperty("jackknife_within_95", jackknife_in);
  RecordProperty("gauss_newton_within_95", gauss_newton_in);
  EXPECT_GE(jackknife_in, trials * 8 / 10);
  EXPECT_LT(gauss_newton_in, trials * 6 / 10);
}

// Errors made only of an image-frame offset and a marker-frame offset
// turned with each sample's marker rotation: the split gives both back
// and leaves nothing; one rotation per error is required.
TEST(RobotChain, SplitConstantOffsetsRecoversBothOffsets) {
  const test::ChainTruth t = SimulateChain(Noiseless());
  const Eigen::Vector3d c_im(0.2, -0.1, 0.05), c_M(0.03, -0.02, 0.45);
  std::vector<Eigen::Vector3d> errors;
  std::vector<Eigen::Matrix3d> rotations;
  for (const RobotChainSample& s : t.samples) {
    rotations.push_back(s.T_image_marker.rotation());
    errors.push_back(c_im + rotations.back() * c_M);
  }
  const ConstantOffsets split = SplitConstantOffsets(errors, rotations);
  EXPECT_LT((split.image - c_im).norm(), 1e-12);
  EXPECT_LT((split.marker - c_M).norm(), 1e-12);
  for (const Eigen::Vector3d& r : split.rest) EXPECT_LT(r.norm(), 1e-12);
  EXPECT_THROW(SplitConstantOffsets(errors, std::span(rotations).first(3)), std::invalid_argument);
  EXPECT_TRUE(SplitConstantOffsets({}, {}).rest.empty());
}

TEST(RobotChain, TheThreeSigmaBoundFollowsHowTheCovarianceWasFound) {
  ChainSolution s;
  s.covariance_method = "gauss-newton";
  EXPECT_NEAR(ThreeSigmaSquaredMahalanobis(s), 20.06, 0.01);
  s.covariance_method = "jackknife";
  s.covariance_units = 19;
  EXPECT_NEAR(ThreeSigmaSquaredMahalanobis(s), 52.5, 0.1);  // scipy: 6*18/13 * F.ppf(.9973, 6, 13)
}

TEST(RobotChain, TooFewPosesForTheJackknifeFallBackToGaussNewtonAndSaySo) {
  ChainSimOptions o;
  o.samples = 12;  // 12 independent poses < kMinJackknifePoses
  const test::ChainTruth t = SimulateChain(o);
  const ChainSolution s = SolveJoint(t.samples);
  EXPECT_EQ(s.covariance_units, 12);
  EXPECT_EQ(s.covariance_method, "gauss-newton");
  EXPECT_TRUE(s.cov_robot_image);
}

TEST(RobotChain, JumpsAreExcludedAndUnflaggedOutliersRejectedByIndex) {
  ChainSimOptions o;
  o.samples = 80;
  test::ChainTruth t = SimulateChain(o);
  const auto spoil = [&](int i, bool flag) {
    RobotChainSample& s = t.samples[size_t(i)];
    s.T_image_marker = RigidTransform(s.T_image_marker.rotation(),
                                      s.T_image_marker.translation() + Eigen::Vector3d(9, -7, 6));
    s.jump = flag;
  };
  spoil(10, true), spoil(11, true), spoil(40, false), spoil(63, false);
  const ChainSolution s = SolveJoint(t.samples);
  EXPECT_THAT(s.excluded_jumps, ::testing::ElementsAre(10, 11));
  EXPECT_THAT(s.rejected_outliers, ::testing::ElementsAre(40, 63));
  EXPECT_EQ(s.used.size(), 76u);
  // The rejected samples have no say: the solve equals the one on the data without them.
  std::vector<RobotChainSample> clean;
  for (const RobotChainSample& x : t.samples)
    if (x.index != 10 && x.index != 11 && x.index != 40 && x.index != 63) clean.push_back(x);
  const ChainSolution c = SolveJoint(clean);
  EXPECT_LT(CompareTransforms(s.T_robot_image, c.T_robot_image).translation_mm, 1e-4);
  EXPECT_LT(CompareTransforms(s.T_wrist_marker, c.T_wrist_marker).rotation_rad, 1e-6);
  const ChainSolution two = SolveTwoStep(t.samples, t.T_wrist_marker);
  EXPECT_THAT(two.excluded_jumps, ::testing::ElementsAre(10, 11));
}

TEST(RobotChain, TooFewPosesAreNamed) {
  ChainSimOptions o = Noiseless();
  o.samples = 5;
  const test::ChainTruth t = SimulateChain(o);
  EXPECT_THAT([&] { SolveJoint(t.samples); },
              ::testing::ThrowsMessage<ChainInputError>(::testing::HasSubstr("too few poses: 5 usable")));
  EXPECT_THAT([&] { SolveTwoStep(t.samples, t.T_wrist_marker); },
              ::testing::ThrowsMessage<ChainInputError>(::testing::HasSubstr("at least 6")));
}

TEST(RobotChain, RotationAboutOneAxisOnlyIsDegenerateAndTheMissingAxisIsNamed) {
  ChainSimOptions o = Noiseless();
  o.wrist_roll_only = true;  // joint 6 turns; joints 1-3 move 0.03 rad
  const test::ChainTruth t = SimulateChain(o);
  try {
    SolveJoint(t.samples);
    FAIL() << "degenerate motion accepted";
  } catch (const ChainInputError& e) {
    const std::string m = e.what();
    EXPECT_THAT(m, ::testing::HasSubstr("rotation diversity"));
    EXPECT_THAT(m, ::testing::HasSubstr("is missing"));
    // Joint 6 turns about the flange's z axis: the rotation present is
    // about the wrist's z, named as such.
    EXPECT_THAT(m, ::testing::ContainsRegex("only about the axis \\(-?0\\.0[0-9], -?0\\.0[0-9], -?1\\.00\\)"));
  }
  // The paper's method needs no rotation diversity.
  EXPECT_NO_THROW(SolveTwoStep(t.samples, t.T_wrist_marker));
}

TEST(RobotChain, NoRotationAtAllIsDegenerate) {
  std::vector<RobotChainSample> s(10);
  for (int i = 0; i < 10; ++i) {
    s[size_t(i)].index = i;
    s[size_t(i)].T_robot_wrist = RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(i, i * i, 3 * i));
    s[size_t(i)].T_image_marker = s[size_t(i)].T_robot_wrist;
  }
  EXPECT_THAT([&] { CheckRotationDiversity(s); },
              ::testing::ThrowsMessage<ChainInputError>(::testing::HasSubstr("hardly rotates")));
}

TEST(Iso9283, HandBuiltVisitsGiveTheStandardsFigures) {
  // Identity chain: attained = tracker pose, commanded = robot pose.
  ChainSolution sol;
  const RigidTransform commanded(Eigen::Matrix3d::Identity(), Eigen::Vector3d(100, 0, 0));
  // Four cycles: positions at +-0.1 mm in x around (100.2, 0, 0); rotation
  // deviations about z of 0.01 +- 0.002 rad.
  const double dx[4] = {0.1, -0.1, 0.1, -0.1}, dc[4] = {0.012, 0.008, 0.012, 0.008};
  std::vector<RobotChainSample> samples;
  for (int j = 0; j < 4; ++j) {
    RobotChainSample s;
    s.index = j;
    s.visit = 0;
    s.T_robot_wrist = commanded;
    s.T_image_marker = RigidTransform(ExpSO3({0, 0, dc[j]}), Eigen::Vector3d(100.2 + dx[j], 0, 0));
    samples.push_back(s);
  }
  const std::vector<PoseFigures> f = EvaluateIso9283(samples, sol);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].cycles, 4);
  EXPECT_NEAR(f[0].AP_p, 0.2, 1e-9);
  EXPECT_NEAR(f[0].AP_abc.z(), 0.010, 1e-9);
  EXPECT_NEAR(f[0].AP_abc.x(), 0, 1e-12);
  // l_j = 0.1 for every cycle: S_l = 0, RP_l = 0.1.
  EXPECT_NEAR(f[0].RP_l, 0.1, 1e-9);
  // S_c = sqrt(4 * 0.002^2 / 3).
  EXPECT_NEAR(f[0].RP_abc.z(), 3 * std::sqrt(4 * 0.002 * 0.002 / 3), 1e-9);
}

TEST(Iso9283, RepeatabilityOfTheSimulatedRobotMatchesItsTrueScatter) {
  ChainSimOptions o;
  o.samples = 60;
  o.visits = 5;
  o.cycles = kIso9283Cycles;
  o.noise.position = Eigen::Vector3d::Constant(0.004);  // a measuring system far below the robot's RP
  o.noise.rotation = Eigen::Vector3d::Constant(1e-5);
  const test::ChainTruth t = SimulateChain(o);
  const ChainSolution sol = SolveJoint(t.samples);
  const std::vector<PoseFigures> f = EvaluateIso9283(t.samples, sol);
  ASSERT_EQ(f.size(), 5u);
  for (const PoseFigures& p : f) {
    EXPECT_EQ(p.cycles, kIso9283Cycles);
    // RP_l from the true positions of the same cycles.
    std::vector<Eigen::Vector3d> truth;
    for (size_t i = 0; i < t.samples.size(); ++i)
      if (t.samples[i].visit == p.visit) truth.push_back(t.true_marker_in_robot[i]);
    Eigen::Vector3d bary = Eigen::Vector3d::Zero();
    for (const auto& x : truth) bary += x / double(truth.size());
    std::vector<double> l;
    for (const auto& x : truth) l.push_back((x - bary).norm());
    const double rp_true = Mean(l) + 3 * SampleStd(l);
    EXPECT_NEAR(p.RP_l, rp_true, 0.01) << "visit " << p.visit;
    EXPECT_GT(p.RP_l, 0.03);  // the 0.05 mm ball shows
    // AP: no kinematic error in this robot, only its scatter about the
    // command and the chain fit's error (< 0.02 mm).
    EXPECT_LT(p.AP_p, 0.04);
  }
}

}  // namespace
}  // namespace calbench::chain
