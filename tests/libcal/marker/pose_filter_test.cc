// The marker pose filter (eq. 37): convergence on a noisy constant-velocity
// trajectory to the error the noise and the model predict, the innovation
// threshold's re-initialisation after a jump, and tracking loss.
#include "libcal/marker/pose_filter.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include "libcal/marker/marker_shape.h"

namespace calbench {
namespace {

constexpr double kDt = 0.05;  // 20 volumes/s

// One coordinate's constant-velocity filter worked out independently of the
// 12-state code: the steady-state posterior variance (Riccati iteration),
// and the variance of the actual error when the truth has no acceleration
// (the filter's gain applied to measurement noise only: the Lyapunov
// equation A = (I - K H) F A F^T (I - K H)^T + K r K^T).
struct OneAxis {
  double posterior_variance = 0;  // P(0, 0)
  double error_variance = 0;      // A(0, 0)
};

OneAxis SteadyState(double sigma_r, double sigma_a, double v0_sigma, int frames) {
  Eigen::Matrix2d F;
  F << 1, kDt, 0, 1;
  Eigen::Matrix2d Q;
  const double q = sigma_a * sigma_a;
  Q << q * std::pow(kDt, 4) / 4, q * std::pow(kDt, 3) / 2, q * std::pow(kDt, 3) / 2, q * kDt * kDt;
  const double r = sigma_r * sigma_r;
  Eigen::Matrix2d P = Eigen::Vector2d(r, v0_sigma * v0_sigma).asDiagonal();
  Eigen::Matrix2d A = P;
  const Eigen::RowVector2d H(1, 0);
  for (int k = 1; k < frames; ++k) {
    P = F * P * F.transpose() + Q;
    const Eigen::Vector2d K = P.col(0) / (P(0, 0) + r);
    const Eigen::Matrix2d IKH = Eigen::Matrix2d::Identity() - K * H;
    P = IKH * P;
    A = IKH * F * A * F.transpose() * IKH.transpose() + K * r * K.transpose();
  }
  return {P(0, 0), A(0, 0)};
}

PoseVector Truth(const PoseVector& start, const PoseVector& velocity, double time) {
  PoseVector p = start + time * velocity;
  p(kPosePsi) = AngleDifference(p(kPosePsi), 0);
  p(kPoseTheta) = WrapAngle(p(kPoseTheta));
  return p;
}

PoseVector Sigmas(const PoseFilterOptions& o) {
  PoseVector s;
  s << o.position_sigma_mm, o.phi_sigma_rad, o.psi_sigma_rad, o.theta_sigma_rad;
  return s;
}

PoseVector Noisy(const PoseVector& truth, const PoseVector& sigma, std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  PoseVector z = truth;
  for (int i = 0; i < 6; ++i) z(i) += sigma(i) * n(rng);
  return z;
}

const PoseVector kStart = (PoseVector() << 10, -4, 35, 0.6, -0.2, 6.0).finished();
// Paper-like speeds: 5 mm/s (the water tank's trajectory stays under
// 10 mm/s), the shaft turning slowly, the roll 1 rad/s (so theta wraps
// through 2 pi during a run).
const PoseVector kVelocity = (PoseVector() << 5, -3, 2, 0.05, -0.04, 1.0).finished();

TEST(ShaftAngles, RoundTripAndDepthComponent) {
  for (double phi : {-1.2, -0.3, 0.0, 0.5, 1.3})
    for (double psi : {-3.0, -1.0, 0.0, 2.0, 3.1}) {
      const Eigen::Vector3d d = ShaftDirection(phi, psi);
      EXPECT_NEAR(d.norm(), 1, 1e-15);
      EXPECT_NEAR(d.z(), std::sin(phi), 1e-15);  // pitch towards depth
      double phi2 = 0, psi2 = 0;
      ShaftAngles(3 * d, phi2, psi2);
      EXPECT_NEAR(phi2, phi, 1e-12);
      EXPECT_NEAR(AngleDifference(psi2, psi), 0, 1e-12);
    }
}

// 300 independent runs of 100 frames (5 s): the error at the last frame
// over the runs, per parameter, against the variance the independent
// one-axis computation predicts. The mean of 300 squared N(0, A) has a
// relative sigma of sqrt(2/300) = 8 %: the ratio must be within 0.72..1.35
// (about 3.5 sigma). The filter's own covariance must equal the Riccati
// solution, and the filtered error must be well below the measurement
// noise (that is what the smoothing is for).
TEST(PoseFilter, ConvergesToTheNoiseJustifiedError) {
  const PoseFilterOptions options;
  const PoseVector sigma = Sigmas(options);
  const double accel[6] = {options.acceleration_sigma_mm_s2, options.acceleration_sigma_mm_s2,
                           options.acceleration_sigma_mm_s2, options.phi_acceleration_sigma_rad_s2,
                           options.psi_acceleration_sigma_rad_s2, options.theta_acceleration_sigma_rad_s2};
  const double v0[6] = {options.initial_velocity_sigma_mm_s, options.initial_velocity_sigma_mm_s,
                        options.initial_velocity_sigma_mm_s, options.initial_angular_rate_sigma_rad_s,
                        options.initial_angular_rate_sigma_rad_s, options.initial_angular_rate_sigma_rad_s};
  constexpr int kRuns = 300, kFrames = 100;
  std::mt19937 rng(7);
  PoseVector sum_squared = PoseVector::Zero();
  PoseFilter filter(options);
  for (int run = 0; run < kRuns; ++run) {
    filter.Reset();
    FilterStep step;
    for (int k = 0; k < kFrames; ++k) {
      const double t = 100 * run + k * kDt;  // time keeps increasing across runs
      step = filter.Update(t, Noisy(Truth(kStart, kVelocity, k * kDt), sigma, rng));
      ASSERT_EQ(step.status, k == 0 ? FilterStatus::kInitialised : FilterStatus::kAccepted)
          << "run " << run << " frame " << k << " d2 " << step.mahalanobis2;
    }
    ASSERT_TRUE(step.pose);
    sum_squared += PoseDifference(*step.pose, Truth(kStart, kVelocity, (kFrames - 1) * kDt)).array().square().matrix();
    if (run == 0) {
      for (int i = 0; i < 6; ++i) {
        const OneAxis expected = SteadyState(sigma(i), accel[i], v0[i], kFrames);
        EXPECT_NEAR(step.covariance(i, i), expected.posterior_variance, 1e-9 * expected.posterior_variance) << i;
      }
      EXPECT_NEAR(step.velocity(kPoseX), kVelocity(kPoseX), 3);  // sqrt(P_vv) is ~1 mm/s
    }
  }
  for (int i = 0; i < 6; ++i) {
    const OneAxis expected = SteadyState(sigma(i), accel[i], v0[i], kFrames);
    const double ratio = sum_squared(i) / kRuns / expected.error_variance;
    EXPECT_GT(ratio, 0.72) << "parameter " << i;
    EXPECT_LT(ratio, 1.35) << "parameter " << i;
    EXPECT_LT(std::sqrt(expected.error_variance), 0.75 * sigma(i)) << "parameter " << i;
  }
}

// A step of 5 mm in x (the innovation's sigma is ~0.56 mm, so the gate of
// sqrt(33.1) = 5.75 sigma is ~3.2 mm) or a roll off by a third of a turn (a
// wrong set of ridges) re-initialises the filter at the measurement and is
// flagged; the frames after it are fused normally.
TEST(PoseFilter, InjectedJumpReinitialisesAndIsFlagged) {
  const PoseFilterOptions options;
  const PoseVector sigma = Sigmas(options);
  for (const int jumped : {int(kPoseX), int(kPoseTheta)}) {
    SCOPED_TRACE(jumped);
    PoseVector offset = PoseVector::Zero();
    offset(jumped) = jumped == kPoseX ? 5.0 : 2 * std::numbers::pi / 3;
    std::mt19937 rng(11);
    PoseFilter filter(options);
    for (int k = 0; k < 80; ++k) {
      PoseVector truth = Truth(kStart, kVelocity, k * kDt);
      if (k >= 40) truth = Truth(truth + offset, PoseVector::Zero(), 0);
      const PoseVector z = Noisy(truth, sigma, rng);
      const FilterStep step = filter.Update(k * kDt, z);
      if (k == 40) {
        EXPECT_EQ(step.status, FilterStatus::kReinitialised);
        EXPECT_GT(step.mahalanobis2, options.innovation_gate);
        ASSERT_TRUE(step.pose);
        EXPECT_LT(PoseDifference(*step.pose, z).norm(), 1e-12);  // restarted at the measurement
      } else if (k > 0) {
        EXPECT_EQ(step.status, FilterStatus::kAccepted) << "frame " << k << " d2 " << step.mahalanobis2;
      }
      if (k == 79) {
        // Converged again on the moved marker: within 4 sigma of the filter's own covariance.
        const PoseVector e = PoseDifference(*step.pose, truth);
        for (int i = 0; i < 6; ++i) EXPECT_LT(std::abs(e(i)), 4 * std::sqrt(step.covariance(i, i))) << i;
      }
    }
  }
}

// Without measurements the filter coasts on its velocity (the predicted
// pose stays within 4 sigma of the truth and the search region grows), and
// after lost_after frames it reports the loss: no pose, no prediction,
// and the next measurement starts a new track.
TEST(PoseFilter, TrackingLossIsReported) {
  PoseFilterOptions options;
  options.lost_after = 4;
  const PoseVector sigma = Sigmas(options);
  std::mt19937 rng(3);
  PoseFilter filter(options);
  int k = 0;
  for (; k < 60; ++k) filter.Update(k * kDt, Noisy(Truth(kStart, kVelocity, k * kDt), sigma, rng));
  double radius = filter.Predict(k * kDt)->position_radius_mm;
  for (int missed = 1; missed <= 3; ++missed, ++k) {
    const FilterStep step = filter.Coast(k * kDt);
    EXPECT_EQ(step.status, FilterStatus::kCoasted);
    EXPECT_EQ(step.frames_without_measurement, missed);
    ASSERT_TRUE(step.pose);
    const PoseVector e = PoseDifference(*step.pose, Truth(kStart, kVelocity, k * kDt));
    for (int i = 0; i < 6; ++i) EXPECT_LT(std::abs(e(i)), 4 * std::sqrt(step.covariance(i, i))) << i;
    const double next = filter.Predict((k + 1) * kDt)->position_radius_mm;
    EXPECT_GT(next, radius);
    radius = next;
  }
  const FilterStep lost = filter.Coast(k++ * kDt);
  EXPECT_EQ(lost.status, FilterStatus::kLost);
  EXPECT_FALSE(lost.pose);
  EXPECT_FALSE(filter.tracking());
  EXPECT_FALSE(filter.Predict(k * kDt));
  EXPECT_EQ(filter.Coast(k++ * kDt).status, FilterStatus::kLost);
  EXPECT_EQ(filter.Update(k * kDt, Truth(kStart, kVelocity, k * kDt)).status, FilterStatus::kInitialised);
}

// The search region of a converged track holds the next measurement: over
// 2000 frames of a truth that moves with the model's own random
// acceleration, the share of measured positions outside
// position_radius_mm is below the gate's 1e-5 bound on the full 6-D
// innovation (a sphere over the largest sigma is larger still); none of
// 2000 should fall outside (expected count 0.02).
TEST(PoseFilter, PredictedSearchRegionHoldsTheNextMeasurement) {
  const PoseFilterOptions options;
  const PoseVector sigma = Sigmas(options);
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 1);
  PoseFilter filter(options);
  PoseVector truth = kStart, velocity = kVelocity;
  int outside = 0;
  for (int k = 0; k < 2000; ++k) {
    const PoseVector z = Noisy(truth, sigma, rng);
    if (k > 0) {
      const PosePrediction p = *filter.Predict(k * kDt);
      if ((z.head<3>() - p.pose.head<3>()).norm() > p.position_radius_mm) ++outside;
    }
    filter.Update(k * kDt, z);
    for (int i = 0; i < 3; ++i) {
      const double a = options.acceleration_sigma_mm_s2 * n(rng);
      truth(i) += velocity(i) * kDt + a * kDt * kDt / 2;
      velocity(i) += a * kDt;
    }
    truth.tail<3>() += velocity.tail<3>() * kDt;
  }
  EXPECT_EQ(outside, 0);
}

TEST(PoseFilter, RefusesBadOptionsTimesAndMeasurements) {
  PoseFilterOptions bad;
  bad.theta_sigma_rad = 0;
  EXPECT_THROW(PoseFilter{bad}, std::invalid_argument);
  bad = {};
  bad.lost_after = 0;
  EXPECT_THROW(PoseFilter{bad}, std::invalid_argument);
  PoseFilter filter;
  filter.Update(1.0, kStart);
  EXPECT_THROW(filter.Update(1.0, kStart), std::invalid_argument);  // time must increase
  EXPECT_THROW(filter.Coast(0.5), std::invalid_argument);
  PoseVector nan = kStart;
  nan(kPoseY) = std::nan("");
  EXPECT_THROW(filter.Update(2.0, nan), std::invalid_argument);
}

}  // namespace
}  // namespace calbench
