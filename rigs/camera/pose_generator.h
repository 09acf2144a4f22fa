// Good calibration sets: board poses that cover the image (corners, edges,
// centre), span a depth range and tilt the board strongly about both
// in-plane axes, as calibration practice (and mrcal's guidance) asks.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"
#include "rigs/camera/scene.h"

namespace calbench {

struct PoseGeneratorOptions {
  int num_poses = 20;
  // Camera-to-board-centre distance range; <= 0 picks one from the board
  // size so the board spans ~35 % .. 80 % of the image width.
  double min_distance_mm = 0;
  double max_distance_mm = 0;
  double max_tilt_rad = 45.0 * 3.14159265358979323846 / 180.0;  // about board x and y
  double max_roll_rad = 20.0 * 3.14159265358979323846 / 180.0;  // about the board normal
  // Every corner (and the printed area's outline) inside the imager by
  // margin_px. When false, partial_fraction of the poses are placed partly
  // outside the image (for AprilGrid tests); the rest stay fully visible.
  bool require_full_view = true;
  double partial_fraction = 1.0 / 3.0;
  double margin_px = 8;
  // Which face the camera looks at: false = the board's -z side (mrcal /
  // OpenCV chessboards: image x along board x, image y along board y);
  // true = the +z front of a Kalibr AprilGrid (its print reads correctly).
  bool view_from_plus_z = false;
  std::uint64_t seed = 0;
};

// T_camera_board poses for a planar board whose corners are
// corners_object and whose printed area is extent. Deterministic in seed.
// The poses cycle over 9 image anchors (centre, 4 corners, 4 edge centres)
// so any 9 consecutive poses cover the image. Board frames face the camera
// as options.view_from_plus_z says; the TargetPattern overload sets it
// for AprilGrids.
std::vector<RigidTransform> GeneratePoses(const LensModel& camera,
                                          const std::vector<Eigen::Vector3d>& corners_object,
                                          const Rect2& extent,
                                          const PoseGeneratorOptions& options = {});
std::vector<RigidTransform> GeneratePoses(const LensModel& camera, const TargetPattern& pattern,
                                          const PoseGeneratorOptions& options = {});

// Angle (radians, 0..pi/2) between the board normal and the optical axis.
double TiltAngle(const RigidTransform& T_camera_board);

}  // namespace calbench
