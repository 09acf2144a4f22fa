// Volumes from the 3-D probe twin (rigs/ultrasound/volume_twin.h) for the
// tracker's tests: the paper's x4 probe and instrument (3 mm steel shaft,
// Example 2 marker of 0.5 mm tubes) on a smaller grid (64 x 40 x 96 voxels
// of the paper's spacing, 19 x 15 x 30 mm) so that a render costs tens of ms.
#pragma once

#include <Eigen/Core>

#include <string>

#include "rigs/ultrasound/volume_twin.h"

namespace calbench::testing {

inline rigs::VolumeProbe SmallTwinProbe() {
  rigs::VolumeProbe p = rigs::ReadVolumeProbeFile(std::string(CALBENCH_FIXTURES_DIR) + "/transducers/x4-volume.json");
  p.size = {64, 40, 96};
  p.origin_im = {-0.5 * 63 * p.spacing.x(), -0.5 * 39 * p.spacing.y(), 0};
  p.depth_mm = 30;
  return p;
}

inline rigs::MarkedInstrument PaperInstrument() {
  return rigs::MarkedInstrument{
      ReadMarkerShapeFile(std::string(CALBENCH_FIXTURES_DIR) + "/markers/stoll2012-example2.json")};
}

// The marker frame for a shaft along d through p (im) with roll theta:
// frame A's axes (y toward the apex at the origin im) rotated by theta.
inline RigidTransform TwinMarkerPose(const Eigen::Vector3d& p, const Eigen::Vector3d& d, double theta) {
  const Eigen::Vector3d z = d.normalized();
  const Eigen::Vector3d y = (-p - z * z.dot(-p)).normalized();
  Eigen::Matrix3d R;
  R << y.cross(z), y, z;
  return RigidTransform(R, p) * MarkerTransformInA(theta, 0);
}

}  // namespace calbench::testing
