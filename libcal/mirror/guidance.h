// Operator guidance while collecting mirror poses: which way to tilt the
// mirror next, from the spread of the mirror normals seen so far.
//
// Why spread matters: each image's mirror-plane error enters the unmirrored
// pose rotated by that image's normal; normals spread over a cone average
// those errors out instead of piling them up along one axis, and the
// refinement separates the mirror's and the board's poses only when the
// mirror turns about both of its in-plane axes.
#pragma once

#include <Eigen/Core>
#include <span>
#include <string>

namespace calbench {

struct MirrorPoseAdvice {
  bool enough = false;  // min_images seen and both spreads reached
  // Range (rad) of the normals' tilt about the camera y axis (horizontal:
  // atan2(n_x, n_z)) and about the x axis (vertical: atan2(n_y, n_z)).
  double horizontal_spread_rad = 0;
  double vertical_spread_rad = 0;
  // The ranges in words, naming the components (for the final summary).
  std::string spread;
  // What to do next, e.g. "turn the mirror to face further left". "Left"
  // and "right", "up" and "down" are as seen in the image (camera -x/+x,
  // -y/+y): the direction the mirror's reflecting face should turn to.
  std::string message;
};

// normals: unit mirror normals (camera frame, pointing away from the
// camera) of the accepted images so far. target_spread_rad: the range of
// tilts wanted about each axis.
MirrorPoseAdvice AdviseNextMirrorPose(std::span<const Eigen::Vector3d> normals, int min_images,
                                      double target_spread_rad = 0.17453292519943295 /* 10 deg */);

}  // namespace calbench
