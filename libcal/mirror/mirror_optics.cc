#include "libcal/mirror/mirror_optics.h"

#include <algorithm>
#include <stdexcept>

namespace calbench {

void ValidateMirrorSpec(const MirrorSpec& spec) {
  if (!(spec.board_thickness_mm >= 0)) {
    throw std::invalid_argument("mirror: board thickness must be >= 0 mm");
  }
  if (spec.surface == MirrorSurface::kBackSilvered) {
    if (!(spec.glass_thickness_mm >= 0)) {
      throw std::invalid_argument("mirror: glass thickness must be >= 0 mm");
    }
    if (!(spec.refractive_index >= 1)) {
      throw std::invalid_argument("mirror: refractive index must be >= 1");
    }
  }
}

Plane MirrorFrontSurface(const RigidTransform& T_camera_mirrorboard, const MirrorSpec& spec) {
  Eigen::Vector3d n = T_camera_mirrorboard.rotation().col(2);
  // The board's z axis points into the mirror when its labelling is right;
  // orient explicitly so that a caller's flipped pose cannot flip the plane.
  if (n.dot(T_camera_mirrorboard.translation()) < 0) n = -n;
  return {n, n.dot(T_camera_mirrorboard.translation()) + spec.board_thickness_mm};
}

Eigen::Vector3d VirtualPoint(const Plane& front_surface, const MirrorSpec& spec,
                             SlabModel model, const Eigen::Vector3d& X) {
  return VirtualPoint<double>(front_surface.normal, front_surface.offset, spec, model, X);
}

double ViewingAngle(const Eigen::Vector3d& normal, const Eigen::Vector3d& X) {
  return std::acos(std::clamp(normal.dot(X) / X.norm(), -1.0, 1.0));
}

RigidTransform UnmirrorPose(const Plane& reflecting_plane,
                            const RigidTransform& T_camera_virtual) {
  const Eigen::Matrix3d S = ReflectionMatrix(reflecting_plane.normal);
  const Eigen::Matrix3d D = Eigen::Vector3d(1, 1, -1).asDiagonal();
  return {S * T_camera_virtual.rotation() * D,
          S * T_camera_virtual.translation() +
              2.0 * reflecting_plane.offset * reflecting_plane.normal};
}

std::string SlabModelName(SlabModel model) {
  switch (model) {
    case SlabModel::kRefraction: return "refraction";
    case SlabModel::kGlassThickness: return "glass-thickness";
    case SlabModel::kIgnored: return "ignored";
  }
  return "unknown";
}

}  // namespace calbench
