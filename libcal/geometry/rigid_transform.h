// Rigid transforms, SO(3)/SE(3) exponential and logarithm, rotation averaging.
//
// Naming convention used throughout calbench: a transform named T_a_b maps
// points expressed in frame b into frame a:  p_a = T_a_b * p_b.  Composition
// chains matching inner names: T_a_c = T_a_b * T_b_c.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <span>
#include <vector>

namespace calbench {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Skew-symmetric matrix [w]x with [w]x v = w x v.
Eigen::Matrix3d Hat(const Eigen::Vector3d& w);

// Exponential map of so(3): rotation by |w| radians about w/|w|.
Eigen::Matrix3d ExpSO3(const Eigen::Vector3d& w);
// Logarithm of SO(3), the inverse of ExpSO3 for angles in [0, pi].
Eigen::Vector3d LogSO3(const Eigen::Matrix3d& R);

// Geodesic angle between two rotations, in radians.
double RotationAngleBetween(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b);

// Nearest rotation (Frobenius norm) to an arbitrary 3x3 matrix.
Eigen::Matrix3d ProjectToSO3(const Eigen::Matrix3d& M);

// A proper rigid transform (rotation R, translation t): x -> R x + t.
class RigidTransform {
 public:
  RigidTransform() : R_(Eigen::Matrix3d::Identity()), t_(Eigen::Vector3d::Zero()) {}
  RigidTransform(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) : R_(R), t_(t) {}

  static RigidTransform Identity() { return {}; }
  // From a 4x4 homogeneous matrix (the last row must be 0 0 0 1).
  static RigidTransform FromMatrix(const Eigen::Matrix4d& M);
  // From a rotation vector (axis * angle, rad) and a translation.
  static RigidTransform FromRotationVector(const Eigen::Vector3d& rvec,
                                           const Eigen::Vector3d& t);
  // SE(3) exponential of the twist xi = [omega (rad); v (mm)]: the
  // rotation part is ExpSO3(omega) and the translation is V(omega) v.
  static RigidTransform Exp(const Vector6d& xi);

  const Eigen::Matrix3d& rotation() const { return R_; }
  const Eigen::Vector3d& translation() const { return t_; }
  Eigen::Vector3d rotation_vector() const { return LogSO3(R_); }
  Eigen::Matrix4d matrix() const;

  // Inverse of SE(3) exponential: Exp(Log()) == *this.
  Vector6d Log() const;
  RigidTransform inverse() const { return {R_.transpose(), -R_.transpose() * t_}; }

  RigidTransform operator*(const RigidTransform& other) const {
    return {R_ * other.R_, R_ * other.t_ + t_};
  }
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return R_ * p + t_; }

  // Adjoint of this transform: maps twists in the source frame to the target
  // frame; used to carry 6x6 covariances through compositions.
  Matrix6d Adjoint() const;

 private:
  Eigen::Matrix3d R_;
  Eigen::Vector3d t_;
};

// Chordal L2 mean of rotations refined to the geodesic (Karcher) mean.
// Weights may be empty (all equal). Requires at least one rotation.
Eigen::Matrix3d AverageRotations(std::span<const Eigen::Matrix3d> rotations,
                                 std::span<const double> weights = {});

// Mean of rigid transforms: rotation by AverageRotations, translation by
// the weighted arithmetic mean.
RigidTransform AverageTransforms(std::span<const RigidTransform> transforms,
                                 std::span<const double> weights = {});

// Rotation and translation differences between two transforms, as used in
// every accuracy report: angle in radians, translation distance in mm.
struct TransformError {
  double rotation_rad = 0;
  double translation_mm = 0;
};
TransformError CompareTransforms(const RigidTransform& T_estimate,
                                 const RigidTransform& T_truth);

}  // namespace calbench
