#include "libcal/mirror/guidance.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace calbench {
namespace {

struct Range {
  double lo = 0, hi = 0;
  double span() const { return hi - lo; }
};

template <typename F>
Range TiltRange(std::span<const Eigen::Vector3d> normals, F angle) {
  Range r{1e9, -1e9};
  for (const Eigen::Vector3d& n : normals) {
    r.lo = std::min(r.lo, angle(n));
    r.hi = std::max(r.hi, angle(n));
  }
  return r;
}

int Degrees(double rad) { return int(std::lround(rad * 180.0 / std::numbers::pi)); }

// The mirror's reflecting face points along -n. Its face turns towards the
// image's -x ("left") when n gains +x, i.e. as the horizontal tilt grows.
// Advise the side whose extreme is smaller, to widen the range evenly. The
// component is named: the total tilt of an image (its normal's angle to the
// optical axis) is a different number.
std::string Advice(const Range& r, const char* component, const char* plus_side,
                   const char* minus_side, double target_spread_rad) {
  const bool go_plus = std::abs(r.hi) <= std::abs(r.lo);
  std::ostringstream s;
  s << "turn the mirror to face further " << (go_plus ? plus_side : minus_side) << " ("
    << component << " tilt of the mirror normal so far " << Degrees(r.lo) << ".."
    << Degrees(r.hi) << " deg, a range of " << Degrees(target_spread_rad) << " deg wanted)";
  return s.str();
}

std::string SpreadText(const Range& h, const Range& v, double target_spread_rad) {
  std::ostringstream s;
  s << "mirror normal tilt: horizontal " << Degrees(h.lo) << ".." << Degrees(h.hi)
    << " deg (range " << Degrees(h.span()) << "), vertical " << Degrees(v.lo) << ".."
    << Degrees(v.hi) << " deg (range " << Degrees(v.span()) << "); " << Degrees(target_spread_rad)
    << " deg wanted about each axis";
  return s.str();
}

}  // namespace

MirrorPoseAdvice AdviseNextMirrorPose(std::span<const Eigen::Vector3d> normals, int min_images,
                                      double target_spread_rad) {
  MirrorPoseAdvice advice;
  if (normals.empty()) {
    advice.message = "hold the mirror in front of the camera so that both boards are visible";
    return advice;
  }
  const Range h = TiltRange(normals, [](const Eigen::Vector3d& n) { return std::atan2(n.x(), n.z()); });
  const Range v = TiltRange(normals, [](const Eigen::Vector3d& n) { return std::atan2(n.y(), n.z()); });
  advice.horizontal_spread_rad = h.span();
  advice.vertical_spread_rad = v.span();
  advice.spread = SpreadText(h, v, target_spread_rad);
  const bool spread_ok = h.span() >= target_spread_rad && v.span() >= target_spread_rad;
  advice.enough = spread_ok && int(normals.size()) >= min_images;
  if (advice.enough) {
    advice.message = "enough mirror poses (" + std::to_string(normals.size()) + ")";
  } else if (h.span() < target_spread_rad && h.span() <= v.span()) {
    advice.message = Advice(h, "horizontal", "left", "right", target_spread_rad);
  } else if (v.span() < target_spread_rad) {
    advice.message = Advice(v, "vertical", "up", "down", target_spread_rad);
  } else if (h.span() < target_spread_rad) {
    advice.message = Advice(h, "horizontal", "left", "right", target_spread_rad);
  } else {
    advice.message = "spread is fine; take " + std::to_string(min_images - int(normals.size())) +
                     " more image(s) at any new tilt";
  }
  return advice;
}

}  // namespace calbench
