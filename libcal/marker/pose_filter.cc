#include "libcal/marker/pose_filter.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "libcal/marker/marker_shape.h"

namespace calbench {
namespace {

void RequirePositive(double value, const char* name) {
  if (!(value > 0) || !std::isfinite(value))
    throw std::invalid_argument(std::string("PoseFilterOptions: ") + name + " must be positive and finite");
}

// The angles on the circle take their canonical range: psi [-pi, pi),
// theta [0, 2 pi) as the marker solve reports it.
void WrapAngles(Vector12d& x) {
  x(kPosePsi) = AngleDifference(x(kPosePsi), 0);
  x(kPoseTheta) = WrapAngle(x(kPoseTheta));
}

}  // namespace

Eigen::Vector3d ShaftDirection(double phi, double psi) {
  return {std::cos(phi) * std::cos(psi), std::cos(phi) * std::sin(psi), std::sin(phi)};
}

void ShaftAngles(const Eigen::Vector3d& direction, double& phi, double& psi) {
  const Eigen::Vector3d d = direction.normalized();
  phi = std::asin(std::clamp(d.z(), -1.0, 1.0));
  psi = AngleDifference(std::atan2(d.y(), d.x()), 0);
}

PoseVector PoseDifference(const PoseVector& a, const PoseVector& b) {
  PoseVector d = a - b;
  d(kPosePsi) = AngleDifference(a(kPosePsi), b(kPosePsi));
  d(kPoseTheta) = AngleDifference(a(kPoseTheta), b(kPoseTheta));
  return d;
}

const char* ToString(FilterStatus status) {
  switch (status) {
    case FilterStatus::kInitialised: return "initialised";
    case FilterStatus::kAccepted: return "accepted";
    case FilterStatus::kReinitialised: return "reinitialised";
    case FilterStatus::kCoasted: return "coasted";
    case FilterStatus::kLost: return "lost";
  }
  return "?";
}

PoseFilter::PoseFilter(const PoseFilterOptions& options) : options_(options) {
  for (int i = 0; i < 3; ++i) RequirePositive(options.position_sigma_mm(i), "position_sigma_mm");
  RequirePositive(options.phi_sigma_rad, "phi_sigma_rad");
  RequirePositive(options.psi_sigma_rad, "psi_sigma_rad");
  RequirePositive(options.theta_sigma_rad, "theta_sigma_rad");
  RequirePositive(options.acceleration_sigma_mm_s2, "acceleration_sigma_mm_s2");
  RequirePositive(options.phi_acceleration_sigma_rad_s2, "phi_acceleration_sigma_rad_s2");
  RequirePositive(options.psi_acceleration_sigma_rad_s2, "psi_acceleration_sigma_rad_s2");
  RequirePositive(options.theta_acceleration_sigma_rad_s2, "theta_acceleration_sigma_rad_s2");
  RequirePositive(options.initial_velocity_sigma_mm_s, "initial_velocity_sigma_mm_s");
  RequirePositive(options.initial_angular_rate_sigma_rad_s, "initial_angular_rate_sigma_rad_s");
  RequirePositive(options.innovation_gate, "innovation_gate");
  if (options.lost_after < 1) throw std::invalid_argument("PoseFilterOptions: lost_after must be at least 1");

  PoseVector sigma;
  sigma << options.position_sigma_mm, options.phi_sigma_rad, options.psi_sigma_rad, options.theta_sigma_rad;
  R_ = sigma.array().square().matrix().asDiagonal();
  const double a = options.acceleration_sigma_mm_s2;
  acceleration_variance_ << a * a, a * a, a * a, std::pow(options.phi_acceleration_sigma_rad_s2, 2),
      std::pow(options.psi_acceleration_sigma_rad_s2, 2), std::pow(options.theta_acceleration_sigma_rad_s2, 2);
}

void PoseFilter::Start(double time_s, const PoseVector& z) {
  x_.head<6>() = z;
  x_.tail<6>().setZero();
  WrapAngles(x_);
  P_.setZero();
  P_.topLeftCorner<6, 6>() = R_;
  const double v = options_.initial_velocity_sigma_mm_s, w = options_.initial_angular_rate_sigma_rad_s;
  P_.bottomRightCorner<6, 6>().diagonal() << v * v, v * v, v * v, w * w, w * w, w * w;
  tracking_ = true;
  missed_ = 0;
  time_ = time_s;
  has_time_ = true;
}

void PoseFilter::PredictInPlace(double time_s, Vector12d& x, Matrix12d& P) const {
  const double dt = time_s - time_;
  // Each coordinate's [position; velocity] pair is independent: apply F
  // and Q per pair (the full 12 x 12 product would be mostly zeros).
  for (int i = 0; i < 6; ++i) {
    const int j = i + 6;
    x(i) += dt * x(j);
  }
  // P <- F P F^T with F = [I dt I; 0 I].
  P.topRows<6>() += dt * P.bottomRows<6>();
  P.leftCols<6>() += dt * P.rightCols<6>();
  for (int i = 0; i < 6; ++i) {
    const int j = i + 6;
    const double q = acceleration_variance_(i);
    P(i, i) += q * dt * dt * dt * dt / 4;
    P(i, j) += q * dt * dt * dt / 2;
    P(j, i) += q * dt * dt * dt / 2;
    P(j, j) += q * dt * dt;
  }
  WrapAngles(x);
}

FilterStep PoseFilter::Step(FilterStatus status, double mahalanobis2) const {
  FilterStep s;
  s.status = status;
  s.mahalanobis2 = mahalanobis2;
  s.frames_without_measurement = missed_;
  if (tracking_) {
    s.pose = PoseVector(x_.head<6>());
    s.covariance = P_.topLeftCorner<6, 6>();
    s.velocity = x_.tail<6>();
  }
  return s;
}

FilterStep PoseFilter::Update(double time_s, const PoseVector& z) {
  if (!z.allFinite()) throw std::invalid_argument("PoseFilter::Update: the measurement is not finite");
  if (!std::isfinite(time_s) || (has_time_ && !(time_s > time_)))
    throw std::invalid_argument("PoseFilter::Update: time " + std::to_string(time_s) +
                                " s does not follow the last update's " + std::to_string(time_) + " s");
  if (!tracking_) {
    Start(time_s, z);
    return Step(FilterStatus::kInitialised, std::numeric_limits<double>::quiet_NaN());
  }
  Vector12d x = x_;
  Matrix12d P = P_;
  PredictInPlace(time_s, x, P);
  const PoseVector nu = PoseDifference(z, x.head<6>());
  const PoseMatrix S = P.topLeftCorner<6, 6>() + R_;
  const Eigen::LDLT<PoseMatrix> S_ldlt(S);
  const double d2 = nu.dot(S_ldlt.solve(nu));
  if (!(d2 <= options_.innovation_gate)) {
    Start(time_s, z);
    return Step(FilterStatus::kReinitialised, d2);
  }
  // K = P H^T S^-1; Joseph form keeps P symmetric and positive.
  const Eigen::Matrix<double, 12, 6> PHt = P.leftCols<6>();
  const Eigen::Matrix<double, 12, 6> K = S_ldlt.solve(PHt.transpose()).transpose();
  x += K * nu;
  Matrix12d I_KH = Matrix12d::Identity();
  I_KH.leftCols<6>() -= K;
  P = I_KH * P * I_KH.transpose() + K * R_ * K.transpose();
  WrapAngles(x);
  x_ = x;
  P_ = 0.5 * (P + P.transpose());
  time_ = time_s;
  missed_ = 0;
  return Step(FilterStatus::kAccepted, d2);
}

FilterStep PoseFilter::Coast(double time_s) {
  if (!std::isfinite(time_s) || (has_time_ && !(time_s > time_)))
    throw std::invalid_argument("PoseFilter::Coast: time " + std::to_string(time_s) +
                                " s does not follow the last update's " + std::to_string(time_) + " s");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (!tracking_) {
    time_ = time_s;
    has_time_ = true;
    ++missed_;
    return Step(FilterStatus::kLost, nan);
  }
  PredictInPlace(time_s, x_, P_);
  time_ = time_s;
  ++missed_;
  if (missed_ >= options_.lost_after) {
    tracking_ = false;
    return Step(FilterStatus::kLost, nan);
  }
  return Step(FilterStatus::kCoasted, nan);
}

std::optional<PosePrediction> PoseFilter::Predict(double time_s) const {
  if (!tracking_) return std::nullopt;
  if (!(time_s >= time_)) throw std::invalid_argument("PoseFilter::Predict: time before the last update");
  Vector12d x = x_;
  Matrix12d P = P_;
  PredictInPlace(time_s, x, P);
  PosePrediction p;
  p.pose = x.head<6>();
  p.covariance = P.topLeftCorner<6, 6>();
  p.innovation_covariance = p.covariance + R_;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(p.innovation_covariance.topLeftCorner<3, 3>());
  p.position_radius_mm = std::sqrt(options_.innovation_gate * eig.eigenvalues().maxCoeff());
  return p;
}

}  // namespace calbench
