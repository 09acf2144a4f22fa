#include "libcal/geometry/rigid_transform.h"

#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>

namespace calbench {
namespace {

// Below this angle the series expansions are used: the closed forms divide
// by theta and lose precision.
constexpr double kSmallAngle = 1e-7;

// Left Jacobian V(w) of SO(3), the matrix in t = V(w) v of SE(3) Exp.
Eigen::Matrix3d LeftJacobianSO3(const Eigen::Vector3d& w) {
  const double theta = w.norm();
  const Eigen::Matrix3d W = Hat(w);
  if (theta < kSmallAngle) {
    return Eigen::Matrix3d::Identity() + 0.5 * W + W * W / 6.0;
  }
  const double t2 = theta * theta;
  return Eigen::Matrix3d::Identity() + (1 - std::cos(theta)) / t2 * W +
         (theta - std::sin(theta)) / (t2 * theta) * W * W;
}

Eigen::Matrix3d LeftJacobianInverseSO3(const Eigen::Vector3d& w) {
  const double theta = w.norm();
  const Eigen::Matrix3d W = Hat(w);
  if (theta < kSmallAngle) {
    return Eigen::Matrix3d::Identity() - 0.5 * W + W * W / 12.0;
  }
  const double half = 0.5 * theta;
  const double coeff = (1 - half * std::cos(half) / std::sin(half)) / (theta * theta);
  return Eigen::Matrix3d::Identity() - 0.5 * W + coeff * W * W;
}

std::vector<double> NormalisedWeights(std::size_t n, std::span<const double> weights) {
  if (!weights.empty() && weights.size() != n) {
    throw std::invalid_argument("weights must be empty or one per element");
  }
  std::vector<double> w(n, 1.0);
  if (!weights.empty()) w.assign(weights.begin(), weights.end());
  double sum = 0;
  for (double x : w) {
    if (!(x >= 0)) throw std::invalid_argument("weights must be non-negative");
    sum += x;
  }
  if (sum <= 0) throw std::invalid_argument("weights sum to zero");
  for (double& x : w) x /= sum;
  return w;
}

}  // namespace

Eigen::Matrix3d Hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return W;
}

Eigen::Matrix3d ExpSO3(const Eigen::Vector3d& w) {
  const double theta = w.norm();
  const Eigen::Matrix3d W = Hat(w);
  if (theta < kSmallAngle) {
    return Eigen::Matrix3d::Identity() + W + 0.5 * W * W;
  }
  return Eigen::Matrix3d::Identity() + std::sin(theta) / theta * W +
         (1 - std::cos(theta)) / (theta * theta) * W * W;
}

Eigen::Vector3d LogSO3(const Eigen::Matrix3d& R) {
  // The quaternion route is accurate over the whole range, including angles
  // near pi where the trace formula is ill-conditioned.
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1;
  const Eigen::Vector3d v = q.vec();
  const double s = v.norm();
  if (s < kSmallAngle) {
    return 2.0 * v / q.w();
  }
  const double theta = 2.0 * std::atan2(s, q.w());
  return theta / s * v;
}

double RotationAngleBetween(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b) {
  return LogSO3(R_a.transpose() * R_b).norm();
}

Eigen::Matrix3d ProjectToSO3(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

RigidTransform RigidTransform::FromMatrix(const Eigen::Matrix4d& M) {
  return {M.topLeftCorner<3, 3>(), M.topRightCorner<3, 1>()};
}

RigidTransform RigidTransform::FromRotationVector(const Eigen::Vector3d& rvec,
                                                  const Eigen::Vector3d& t) {
  return {ExpSO3(rvec), t};
}

RigidTransform RigidTransform::Exp(const Vector6d& xi) {
  const Eigen::Vector3d w = xi.head<3>();
  return {ExpSO3(w), LeftJacobianSO3(w) * xi.tail<3>()};
}

Vector6d RigidTransform::Log() const {
  Vector6d xi;
  const Eigen::Vector3d w = LogSO3(R_);
  xi.head<3>() = w;
  xi.tail<3>() = LeftJacobianInverseSO3(w) * t_;
  return xi;
}

Eigen::Matrix4d RigidTransform::matrix() const {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = R_;
  M.topRightCorner<3, 1>() = t_;
  return M;
}

Matrix6d RigidTransform::Adjoint() const {
  // Twist ordering [omega; v]: Ad = [R 0; [t]x R  R].
  Matrix6d A = Matrix6d::Zero();
  A.topLeftCorner<3, 3>() = R_;
  A.bottomRightCorner<3, 3>() = R_;
  A.bottomLeftCorner<3, 3>() = Hat(t_) * R_;
  return A;
}

Eigen::Matrix3d AverageRotations(std::span<const Eigen::Matrix3d> rotations,
                                 std::span<const double> weights) {
  if (rotations.empty()) throw std::invalid_argument("AverageRotations: no rotations");
  const std::vector<double> w = NormalisedWeights(rotations.size(), weights);
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < rotations.size(); ++i) sum += w[i] * rotations[i];
  Eigen::Matrix3d mean = ProjectToSO3(sum);
  // Karcher refinement: a few Gauss-Newton steps on the tangent space.
  for (int iteration = 0; iteration < 20; ++iteration) {
    Eigen::Vector3d step = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < rotations.size(); ++i) {
      step += w[i] * LogSO3(mean.transpose() * rotations[i]);
    }
    mean = mean * ExpSO3(step);
    if (step.norm() < 1e-15) break;
  }
  return mean;
}

RigidTransform AverageTransforms(std::span<const RigidTransform> transforms,
                                 std::span<const double> weights) {
  if (transforms.empty()) throw std::invalid_argument("AverageTransforms: no transforms");
  const std::vector<double> w = NormalisedWeights(transforms.size(), weights);
  std::vector<Eigen::Matrix3d> rotations;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < transforms.size(); ++i) {
    rotations.push_back(transforms[i].rotation());
    t += w[i] * transforms[i].translation();
  }
  return {AverageRotations(rotations, w), t};
}

TransformError CompareTransforms(const RigidTransform& T_estimate,
                                 const RigidTransform& T_truth) {
  return {RotationAngleBetween(T_estimate.rotation(), T_truth.rotation()),
          (T_estimate.translation() - T_truth.translation()).norm()};
}

}  // namespace calbench
