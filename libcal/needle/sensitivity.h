// The needle paper's sensitivity study (Najafi et al. 2015, Fig. 12): Monte
// Carlo over the closed-form pose with Gaussian edge noise, and the effect
// of a constant rotation error in the camera-to-ultrasound calibration.
//
// Geometry (the paper's out-of-plane set-up, all in the ultrasound image
// frame: x lateral, y axial (depth), z elevation, origin on the transducer
// face, the skin at y = 0). The needle meets the image plane z = 0 at the
// target (0, depth, 0); its direction into the tissue is tilted by `tilt`
// from the axial axis towards -z (tilt = its angle to the image plane) and
// then rotated by `yaw` about the axial axis. The first visible marking
// edge is first_edge_above_skin_mm along the needle outside the skin, the
// others follow at spacing_mm. The camera is fixed to the transducer: its
// optical axis lies in the y-z plane at camera_to_plane_deg (25 deg) to the
// image plane, so the angle between the needle and the optical axis is
// tilt + 25 deg (40-90 deg over the paper's 15-65 deg), with x along the
// image's lateral axis; its centre is camera_distance_mm before the middle
// edge of the base case on the optical axis.
//
// The error is |estimated - true| intersection of the needle with the image
// plane (mm), as in Fig. 12; its RMS over the trials is reported.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"

namespace calbench {

struct NeedleConfiguration {
  double depth_mm = 20;  // target depth
  double tilt_deg = 45;  // needle to the image plane
  double yaw_deg = 0;    // about the axial axis
  int num_points = 3;    // marking edges used
};

struct SensitivityGeometry {
  double camera_to_plane_deg = 25;
  double camera_distance_mm = 40;  // a camera on the transducer, close to the needle
  double first_edge_above_skin_mm = 10;
  double spacing_mm = 10;  // the epidural needle's 1 cm markings
};

struct SensitivityOptions {
  SensitivityGeometry geometry;
  NeedleConfiguration base;  // the paper's base case: 20 mm, 45 deg, 0, 3 points
  double edge_sigma_px = 2.5;
  double calibration_error_deg = 1;
  int trials = 500;  // per value
  std::uint64_t seed = 1;
  std::vector<double> depths_mm = {10, 20, 30, 40, 50};
  std::vector<double> tilts_deg = {15, 25, 35, 45, 55, 65};
  std::vector<double> yaws_deg = {-30, -15, 0, 15, 30};
  std::vector<int> point_counts = {3, 4, 5, 6, 7};
};

// One point of one curve of Fig. 12.
struct SensitivityRow {
  // "depth", "tilt", "yaw", "points" (edge noise), "calibration-alpha",
  // "calibration-beta", "calibration-gamma" (a constant rotation error of
  // the calibration about the camera's x, y, z axis, no noise, vs depth).
  std::string scenario;
  double value = 0;  // mm, deg, deg, count, mm
  double rms_error_mm = 0;
  double mean_error_mm = 0;
  int trials = 0;    // successful ones
  int failures = 0;  // trials the pose refused (NeedlePoseError)
};

// The camera pose in the ultrasound image frame (T_image_camera) of the
// geometry, fixed for every configuration.
RigidTransform SensitivityCameraPose(const SensitivityGeometry& geometry, const NeedleConfiguration& base);

// The true marking edges of a configuration in the image frame, ordered
// from the one nearest the tip, and the true target.
struct NeedleTruth {
  std::vector<Eigen::Vector3d> edges_image;
  Eigen::Vector3d target_image = Eigen::Vector3d::Zero();
};
NeedleTruth MakeNeedleTruth(const SensitivityGeometry& geometry, const NeedleConfiguration& config);

// RMS target error of one configuration: `trials` Monte-Carlo draws of edge
// noise sigma_px (0: one noiseless trial) with the calibration error
// R_error applied in the camera frame (the tracker believes T_image_camera *
// R_error). Seeded: the same seed gives the same numbers.
SensitivityRow EvaluateConfiguration(const LensModel& lens, const SensitivityGeometry& geometry,
                                     const RigidTransform& T_image_camera, const NeedleConfiguration& config,
                                     double sigma_px, const Eigen::Matrix3d& R_error, int trials,
                                     std::uint64_t seed);

// All curves of Fig. 12 (a)-(e), in the order of the scenarios above.
std::vector<SensitivityRow> RunSensitivityStudy(const LensModel& lens, const SensitivityOptions& options);

// The paper's camera as the standard (pinhole) model of eq. (1): the
// NeedlePaperCamera's fx, fy, cx, cy without distortion, the model the
// paper's simulation used.
LensModel SensitivityPinholeCamera();

}  // namespace calbench
