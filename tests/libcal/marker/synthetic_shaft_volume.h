// A small synthetic volume for the tracker's unit tests: a shaft whose top
// half (facing the apex) echoes, blurred by a Gaussian of sigma_mm, with
// spherical ridge echoes on its top line at known positions, speckle-like
// multiplicative noise and log compression to 0..255. Exact truth, no
// physics beyond that; the volume twin (rigs/ultrasound/volume_twin.h) is the
// realistic test.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "libcal/ultrasound/volume.h"

namespace calbench::testing {

// The angle between two axes (either sign), degrees.
inline double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(std::abs(a.normalized().dot(b.normalized())), 0.0, 1.0)) * 180 / std::numbers::pi;
}

struct SyntheticShaft {
  Eigen::Vector3d apex = Eigen::Vector3d::Zero();
  Eigen::Vector3d point{0, 0, 25};             // on the axis
  Eigen::Vector3d direction{1, 0.05, 0.35};     // toward the tip
  double tip_s = 8;                             // the tip, mm along direction from point
  double radius = 1.5;
  double sigma = 0.35;                          // blur of the surface echo
  std::vector<double> ridge_s;                  // ridges, mm along direction from point
  double ridge_radius = 0.25;
  double ridge_amplitude = 1.5;
  double noise = 0.3;                           // multiplicative speckle std
  unsigned seed = 1;
};

inline Volume MakeShaftVolume(const SyntheticShaft& shaft, const std::array<int, 3>& size = {100, 56, 120}) {
  const Eigen::Vector3d spacing(0.301, 0.386, 0.314);
  const Eigen::Vector3d origin(-0.5 * (size[0] - 1) * spacing.x(), -0.5 * (size[1] - 1) * spacing.y(), 8);
  Volume volume = Volume::Zeros(size, spacing, origin);
  const Eigen::Vector3d z = shaft.direction.normalized();
  std::mt19937 rng(shaft.seed);
  std::normal_distribution<float> speckle(1.f, float(shaft.noise));
  const double two_s2 = 2 * shaft.sigma * shaft.sigma;
  for (int k = 0; k < size[2]; ++k) {
    for (int j = 0; j < size[1]; ++j) {
      for (int i = 0; i < size[0]; ++i) {
        const Eigen::Vector3d p = volume.Position(i, j, k);
        const Eigen::Vector3d rel = p - shaft.point;
        const double s = rel.dot(z);
        const Eigen::Vector3d q = rel - s * z;
        const double d = q.norm();
        double a = 1e-4;
        if (s <= shaft.tip_s && std::abs(d - shaft.radius) < 4 * shaft.sigma) {
          // Facing the apex: the radial direction toward it.
          const Eigen::Vector3d to_apex = shaft.apex - (shaft.point + s * z);
          const double facing = d > 0 ? q.dot(to_apex) / (d * to_apex.norm()) : 0;
          if (facing > 0) a += facing * facing * std::exp(-(d - shaft.radius) * (d - shaft.radius) / two_s2);
        }
        for (double l : shaft.ridge_s) {
          const Eigen::Vector3d axis_point = shaft.point + l * z;
          Eigen::Vector3d up = shaft.apex - axis_point;
          up = (up - up.dot(z) * z).normalized();
          const Eigen::Vector3d c = axis_point + (shaft.radius + shaft.ridge_radius) * up;
          const double r2 = (p - c).squaredNorm();
          const double w = shaft.ridge_radius + shaft.sigma;
          if (r2 < 16 * w * w) a += shaft.ridge_amplitude * std::exp(-r2 / (2 * w * w));
        }
        const double grey = 255 * (20 * std::log10(a * std::max(0.05f, speckle(rng))) + 50) / 50;
        volume.at(i, j, k) = float(std::clamp(grey, 0.0, 255.0));
      }
    }
  }
  return volume;
}

}  // namespace calbench::testing
