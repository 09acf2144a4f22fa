// Mirror optics: where the reflecting plane of a (possibly back-silvered)
// mirror lies, and the mirror image of a point as the camera sees it.
//
// Geometry (camera frame, mm). The mirror board is printed on a sheet glued
// to the FRONT glass surface, facing the camera; its OpenCV frame has z
// pointing into the mirror, away from the camera. Along the mirror normal n
// (unit, pointing away from the camera, so n.X grows with depth):
//
//   n.X = d_board                        printed face of the mirror board
//   n.X = d_front = d_board + b          front glass surface (b = board and
//                                         adhesive thickness)
//   n.X = d_front + t_g                  silvered back surface
//   n.X = d_front + delta(theta)         effective reflecting plane
//
// A ray at angle theta to n enters the glass, refracts to theta' with
// sin(theta) = n_g sin(theta'), reflects at the silver and leaves shifted
// laterally by 2 t_g tan(theta'): exactly the ray a plain mirror at depth
// delta(theta) = t_g cos(theta) / sqrt(n_g^2 - sin^2(theta)) would reflect.
// So per ray the back-silvered mirror is a plain mirror at that depth; the
// depth tends to t_g / n_g at normal view, never t_g. A first-surface
// mirror has delta = 0. (The weak secondary reflection off the front glass
// surface is ignored: the corner detector locks on the bright silver image.)
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>

#include "libcal/geometry/plane.h"
#include "libcal/geometry/rigid_transform.h"

namespace calbench {

enum class MirrorSurface { kFirstSurface, kBackSilvered };

// How the glass slab of a back-silvered mirror is modelled. Only kRefraction
// is physically right; the two simplifications exist so that tests and
// reports can show the bias they cause.
enum class SlabModel {
  kRefraction,      // delta(theta) per ray (exact)
  kGlassThickness,  // delta = t_g (the naive "width of the mirror")
  kIgnored,         // delta = 0 (reflection at the front glass surface)
};

// The physical mirror: what a fixture file describes.
struct MirrorSpec {
  MirrorSurface surface = MirrorSurface::kFirstSurface;
  double glass_thickness_mm = 0;    // t_g, only used when back-silvered
  double refractive_index = 1.52;   // n_g of the glass
  double board_thickness_mm = 0;    // b: mirror board sheet plus adhesive
};

// Throws std::invalid_argument when the spec is unphysical (negative
// thicknesses, n_g < 1).
void ValidateMirrorSpec(const MirrorSpec& spec);

// delta(theta): depth of the effective reflecting plane behind the front
// glass surface, for a ray whose angle to the normal has cosine cos_theta.
// Templated so that Ceres auto-diff can differentiate it.
template <typename T>
T ReflectingDepth(const MirrorSpec& spec, SlabModel model, const T& cos_theta) {
  if (spec.surface == MirrorSurface::kFirstSurface || model == SlabModel::kIgnored) return T(0);
  if (model == SlabModel::kGlassThickness) return T(spec.glass_thickness_mm);
  using std::sqrt;
  const T sin2 = T(1) - cos_theta * cos_theta;
  const double n2 = spec.refractive_index * spec.refractive_index;
  return T(spec.glass_thickness_mm) * cos_theta / sqrt(T(n2) - sin2);
}

// The front glass surface, from the pose of the mirror board:
// n = R e_z oriented away from the camera, d_front = n.t + b.
Plane MirrorFrontSurface(const RigidTransform& T_camera_mirrorboard, const MirrorSpec& spec);

// Number of fixed-point iterations VirtualPoint uses. delta varies slowly
// with theta (|d delta / d theta| < t_g), and a millimetre of depth changes
// theta by ~1e-3 rad at 100 mm, so each iteration gains ~3 orders of
// magnitude: three reach double precision for any realistic geometry.
inline constexpr int kVirtualPointIterations = 3;

// The mirror image X' of a camera-frame point X, i.e. the point the camera
// sees X at through the mirror: X' = X - 2 (n.X - d) n with
// d = d_front + delta(theta), theta being the angle between n and the ray
// from the camera centre (the origin) to X'. Solved by fixed-point
// iteration, starting from the plain reflection at d_front + delta(0).
// n must be unit and point away from the camera; X in front of the mirror.
template <typename T>
Eigen::Matrix<T, 3, 1> VirtualPoint(const Eigen::Matrix<T, 3, 1>& n, const T& d_front,
                                    const MirrorSpec& spec, SlabModel model,
                                    const Eigen::Matrix<T, 3, 1>& X) {
  const T height = n.dot(X);  // depth of X along n
  T d = d_front + ReflectingDepth(spec, model, T(1));
  Eigen::Matrix<T, 3, 1> Xv = X - T(2) * (height - d) * n;
  for (int i = 0; i < kVirtualPointIterations; ++i) {
    const T cos_theta = n.dot(Xv) / Xv.norm();
    d = d_front + ReflectingDepth(spec, model, cos_theta);
    Xv = X - T(2) * (height - d) * n;
  }
  return Xv;
}

// Convenience overload for double-precision callers.
Eigen::Vector3d VirtualPoint(const Plane& front_surface, const MirrorSpec& spec,
                             SlabModel model, const Eigen::Vector3d& X);

// Viewing angle theta (radians) between the mirror normal and the ray to a
// camera-frame point.
double ViewingAngle(const Eigen::Vector3d& normal, const Eigen::Vector3d& X);

// The pose of a board from the pose of its mirror image, as PnP returns it
// when the reflected corners carry their physical labels (T_v is proper):
// R = S R_v D, t = S t_v + 2 d n with S = I - 2 n n^T, D = diag(1, 1, -1),
// reflecting across `reflecting_plane` (n.X = d). D restores the
// handedness that the mirror flipped; it leaves the board's z = 0 points
// unchanged, which is why a proper PnP pose exists at all.
RigidTransform UnmirrorPose(const Plane& reflecting_plane, const RigidTransform& T_camera_virtual);

// Name of a slab model for reports ("refraction", "glass-thickness", "ignored").
std::string SlabModelName(SlabModel model);

}  // namespace calbench
