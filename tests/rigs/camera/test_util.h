// Shared helpers for the rigs/camera tests: board poses and matching
// detected corners to the twin's truth.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "rigs/camera/scene.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench::test {

inline double Deg(double d) { return d * 3.14159265358979323846 / 180.0; }

// A pose putting the board's printed centre at `centre_camera`, tilted by
// tilt_x, tilt_y (rad) about the board axes.
inline RigidTransform BoardPose(const TargetPattern& pattern, const Eigen::Vector3d& centre_camera,
                                double tilt_x, double tilt_y, double roll = 0) {
  const Rect2 e = Extent(pattern);
  const Eigen::Vector3d c(0.5 * (e.x_min + e.x_max), 0.5 * (e.y_min + e.y_max), 0);
  const Eigen::Matrix3d R = ExpSO3({tilt_x, 0, 0}) * ExpSO3({0, tilt_y, 0}) * ExpSO3({0, 0, roll});
  return {R, centre_camera - R * c};
}

inline std::vector<Eigen::Vector2d> Pixels(const std::vector<CornerView>& views) {
  std::vector<Eigen::Vector2d> out;
  for (const CornerView& v : views) out.push_back(v.pixel);
  return out;
}

inline double Rms(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
  double sum = 0;
  for (std::size_t i = 0; i < a.size(); ++i) sum += (a[i] - b[i]).squaredNorm();
  return std::sqrt(sum / double(a.size()));
}

// RMS against the truth in OpenCV's order or reversed (the board's 180
// degree ambiguity), whichever matches.
inline double OrderedRms(const std::vector<Eigen::Vector2d>& detected,
                         const std::vector<Eigen::Vector2d>& truth) {
  if (detected.size() != truth.size()) return std::numeric_limits<double>::infinity();
  std::vector<Eigen::Vector2d> reversed(truth.rbegin(), truth.rend());
  return std::min(Rms(detected, truth), Rms(detected, reversed));
}

// RMS after matching every detection to its nearest truth (mirror images
// relabel the corners).
inline double NearestRms(const std::vector<Eigen::Vector2d>& detected,
                         const std::vector<Eigen::Vector2d>& truth) {
  double sum = 0;
  for (const Eigen::Vector2d& d : detected) {
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector2d& t : truth) best = std::min(best, (d - t).squaredNorm());
    sum += best;
  }
  return std::sqrt(sum / double(detected.size()));
}

}  // namespace calbench::test
