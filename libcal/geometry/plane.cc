#include "libcal/geometry/plane.h"

#include <cmath>
#include <stdexcept>

namespace calbench {

Plane Plane::FromNormalOffset(const Eigen::Vector3d& n, double d) {
  const double norm = n.norm();
  if (!(norm > 0)) throw std::invalid_argument("Plane: zero normal");
  return {n / norm, d / norm};
}

Plane Plane::FromFrameXY(const RigidTransform& T_a_b) {
  const Eigen::Vector3d n = T_a_b.rotation().col(2);
  return {n, n.dot(T_a_b.translation())};
}

Plane Plane::FacingOrigin() const {
  return offset >= 0 ? *this : Plane{-normal, -offset};
}

Eigen::Matrix3d ReflectionMatrix(const Eigen::Vector3d& unit_normal) {
  return Eigen::Matrix3d::Identity() - 2.0 * unit_normal * unit_normal.transpose();
}

Eigen::Vector3d ReflectPoint(const Plane& plane, const Eigen::Vector3d& X) {
  return ReflectionMatrix(plane.normal) * X + 2.0 * plane.offset * plane.normal;
}

Eigen::Vector3d ReflectDirection(const Plane& plane, const Eigen::Vector3d& v) {
  return ReflectionMatrix(plane.normal) * v;
}

Eigen::Matrix4d ReflectionHomogeneous(const Plane& plane) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = ReflectionMatrix(plane.normal);
  M.topRightCorner<3, 1>() = 2.0 * plane.offset * plane.normal;
  return M;
}

bool IntersectRay(const Plane& plane, const Eigen::Vector3d& origin,
                  const Eigen::Vector3d& direction, double* s) {
  const double denom = plane.normal.dot(direction);
  if (std::abs(denom) < 1e-15) return false;
  const double t = (plane.offset - plane.normal.dot(origin)) / denom;
  if (!(t > 0)) return false;
  *s = t;
  return true;
}

}  // namespace calbench
