#include "rigs/marker/shaft_placement.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace calbench::rigs {

RigidTransform ShaftPlacement::ImageShaft(const MarkerLocation& w) const {
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(), z(0, std::cos(w.phi), std::sin(w.phi));
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  return {R, Eigen::Vector3d(w.x, 0, w.z)};
}

RigidTransform ShaftPlacement::WristTarget(const MarkerLocation& where) const {
  return T_base_image * ImageShaft(where) * T_wrist_shaft.inverse();
}

MarkerLocation ShaftPlacement::LocationOf(const RigidTransform& T_base_wrist, double* t) const {
  const RigidTransform T_image_shaft = T_base_image.inverse() * T_base_wrist * T_wrist_shaft;
  const Eigen::Vector3d o = T_image_shaft.translation(), u = T_image_shaft.rotation().col(2);
  if (std::abs(u.y()) < 1e-9) throw std::invalid_argument("shaft placement: the shaft lies in the image plane y = 0");
  const double s = -o.y() / u.y();  // o + s u is on y = 0
  const Eigen::Vector3d crossing = o + s * u;
  if (t) *t = -s;
  return {crossing.x(), crossing.z(), std::atan2(u.z(), u.y())};
}

std::vector<MarkerLocation> PaperMarkerLocations() {
  std::vector<MarkerLocation> out;
  const double xz[5][2] = {{0, 50}, {-15, 35}, {15, 35}, {-15, 65}, {15, 65}};
  for (double phi : {30.0, 45.0, 60.0}) {
    for (const auto& p : xz) out.push_back({p[0], p[1], phi * std::numbers::pi / 180});
  }
  return out;
}

}  // namespace calbench::rigs
