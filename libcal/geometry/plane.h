// Planes and the reflection across a plane (mirror geometry).
#pragma once

#include <Eigen/Core>

#include "libcal/geometry/rigid_transform.h"

namespace calbench {

// The plane { X : n . X = d } with unit normal n.
struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0;  // d, in mm

  // Normalises n (and scales d with it). Throws on a zero normal.
  static Plane FromNormalOffset(const Eigen::Vector3d& n, double d);
  // The plane z = 0 of a frame, expressed in the frame that T_a_b maps into.
  static Plane FromFrameXY(const RigidTransform& T_a_b);

  double SignedDistance(const Eigen::Vector3d& X) const { return normal.dot(X) - offset; }
  // The same plane with n and d negated so that d >= 0 (the origin lies on
  // the negative side), the orientation the mirror model uses.
  Plane FacingOrigin() const;
  // The plane translated by delta along its normal.
  Plane Shifted(double delta) const { return {normal, offset + delta}; }
};

// S = I - 2 n n^T, the (improper, det -1) linear part of the reflection.
Eigen::Matrix3d ReflectionMatrix(const Eigen::Vector3d& unit_normal);

// X' = S X + 2 d n: the mirror image of a point.
Eigen::Vector3d ReflectPoint(const Plane& plane, const Eigen::Vector3d& X);

// Direction (no translation part) reflected: v' = S v.
Eigen::Vector3d ReflectDirection(const Plane& plane, const Eigen::Vector3d& v);

// The 4x4 homogeneous reflection [S 2dn; 0 1]. It is its own inverse.
Eigen::Matrix4d ReflectionHomogeneous(const Plane& plane);

// Intersection of the ray origin + s * direction (s > 0) with the plane.
// Returns false when the ray is parallel to the plane or points away.
bool IntersectRay(const Plane& plane, const Eigen::Vector3d& origin,
                  const Eigen::Vector3d& direction, double* s);

}  // namespace calbench
