// Plane-to-plane homographies (target plane -> pixels, pattern -> image).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>  // homogeneous(), hnormalized()
#include <optional>
#include <span>

namespace calbench {

// The homography H with pixels[i] ~ H * plane[i] (homogeneous), by the
// Hartley-normalised DLT: exact for 4 points, least squares (algebraic)
// for more. Scaled to |H| = 1. nullopt for fewer than 4 points, unequal
// spans or points that do not determine H (all on one line).
std::optional<Eigen::Matrix3d> FitHomography(std::span<const Eigen::Vector2d> plane,
                                             std::span<const Eigen::Vector2d> pixels);

// H applied to a plane point (dehomogenised).
inline Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& H, const Eigen::Vector2d& p) {
  return (H * p.homogeneous()).hnormalized();
}

}  // namespace calbench
