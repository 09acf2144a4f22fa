// Point-set registration: Umeyama's least-squares similarity / rigid fit.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>

#include "libcal/geometry/rigid_transform.h"

namespace calbench {

// x_a = scale * R * x_b + t.
struct Similarity {
  double scale = 1;
  RigidTransform T;  // rotation and translation
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const {
    return scale * (T.rotation() * p) + T.translation();
  }
};

// Least-squares T_a_b with points_a[i] ~ T_a_b * points_b[i] (Umeyama 1991,
// equivalent to Horn's closed form). Returns nullopt for fewer than 3 points
// or a degenerate (collinear) configuration.
std::optional<RigidTransform> RegisterRigid(std::span<const Eigen::Vector3d> points_b,
                                            std::span<const Eigen::Vector3d> points_a);

// As RegisterRigid, also estimating a uniform scale.
std::optional<Similarity> RegisterSimilarity(std::span<const Eigen::Vector3d> points_b,
                                             std::span<const Eigen::Vector3d> points_a);

// Root-mean-square of |points_a[i] - T_a_b * points_b[i]|.
double RegistrationRms(const RigidTransform& T_a_b, std::span<const Eigen::Vector3d> points_b,
                       std::span<const Eigen::Vector3d> points_a);

}  // namespace calbench
