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
// others follow at spacing_mm. In the tilt curve the needle pivots about
// the target (the depth stays the base case's 20 mm, as the paper's "the
// intersection depth was 20 mm"); NeedlePivot::kMarkings is the other
// reading (the markings stay put, the depth follows), kept to show why it
// is not the paper's.
//
// The camera is fixed to the transducer: its optical axis lies in the y-z
// plane at camera_to_plane_deg (25 deg) to the image plane, looking down and
// out towards the needle, so the angle between the needle and the optical
// axis is tilt + 25 deg (40-90 deg over the paper's 15-65 deg; 67 deg at the
// stage test's 42 deg). Its y axis is the image's lateral axis, so the
// needle runs along the imager's long side (1288 px) and a rotation about
// the camera's y axis (beta) is the one about the lateral axis: the one that
// moves the target most, as Fig. 12e says. Where on the transducer: the
// paper does not say, so FitCameraToFieldOfView places it as close to the
// needle as it can be while every marking edge of the tilt curve (15-65 deg
// at the base depth) stays inside the imager (the paper: distance matters
// most; "tilted as much as possible while trying to keep it in the field
// of view").
//
// The error is |estimated - true| intersection of the needle with the image
// plane (mm), as in Fig. 12; its RMS over the trials is reported, with the
// distance of the true target from the estimated line, the tip error (tip
// at the target) and the direction error beside it.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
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

// What the needle turns about when its tilt changes (the tilt curve).
enum class NeedlePivot {
  kTarget,    // the target stays at the configuration's depth
  kMarkings,  // the base case's middle edge stays put; the depth follows
};

struct SensitivityGeometry {
  double camera_to_plane_deg = 25;
  double first_edge_above_skin_mm = 10;
  double spacing_mm = 10;  // the epidural needle's 1 cm markings
  NeedlePivot pivot = NeedlePivot::kTarget;
};

// The camera centre at (0, -height_mm, elevation_mm) in the image frame:
// height above the skin, distance out of the image plane towards the needle.
struct CameraPlacement {
  double height_mm = 0;
  double elevation_mm = 0;
};

// Where a rotation error of the calibration turns the tracker's needle
// about. The paper does not say which way its "calibration matrix" maps;
// if it takes ultrasound-image points to the camera (p_C = R p_I + t), an
// error in R turns about the image origin (on the transducer face), about
// the camera's axes: a 1 deg beta error moves a target at depth D, tilt t by
// ~D cot(t) pi / 180 (1.05 mm at 60 mm, 45 deg; 1.08 exactly), Fig. 12e's
// "up to 1 mm at the depth of 60 mm", wherever the camera is. If it takes
// camera points to the image, the error turns about the camera centre: a
// target at depth D then moves by ~(c + (D + h) cot t) pi / 180 for a camera
// h above the skin and c out of the plane, >= 2.2 mm at 60 mm for every
// placement that sees the base case (CalibrationErrorOverPlacements), so
// that reading cannot give Fig. 12e and the image origin is the default.
enum class CalibrationErrorPivot { kImageOrigin, kCameraCentre };

struct CalibrationError {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // in the camera frame
  CalibrationErrorPivot pivot = CalibrationErrorPivot::kImageOrigin;
};

struct SensitivityOptions {
  SensitivityGeometry geometry;
  std::optional<CameraPlacement> camera;  // unset: FitCameraToFieldOfView over the tilt curve
  NeedleConfiguration base;               // the paper's base case: 20 mm, 45 deg, 0, 3 points
  double edge_sigma_px = 2.5;
  double calibration_error_deg = 1;
  CalibrationErrorPivot calibration_pivot = CalibrationErrorPivot::kImageOrigin;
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
  double rms_error_mm = 0;  // the intersection with the image plane
  double mean_error_mm = 0;
  double rms_line_distance_mm = 0;  // of the true target from the estimated line
  double rms_tip_error_mm = 0;      // the tip, placed at the target
  double rms_direction_deg = 0;
  int trials = 0;    // successful ones
  int failures = 0;  // trials the pose refused (NeedlePoseError)
  // The configuration's geometry (truth): where the target is, the camera
  // to the middle edge, the middle edge to the target, and how many edges
  // fall outside the imager (the study's pinhole does not clip).
  double target_depth_mm = 0;
  double camera_to_edges_mm = 0;
  double edges_to_target_mm = 0;
  int edges_outside_imager = 0;
};

// The camera pose in the ultrasound image frame (T_image_camera).
RigidTransform SensitivityCameraPose(const SensitivityGeometry& geometry, const CameraPlacement& placement);

// The placement on the axis through the middle edge of `config`, distance_mm
// before it (the camera that moves with the needle, for comparison).
CameraPlacement CameraViewingMiddleEdge(const SensitivityGeometry& geometry, const NeedleConfiguration& base,
                                        const NeedleConfiguration& config, double distance_mm);

// The closest placement (least distance to the farthest edge, 0.5 mm grid)
// from which every edge of every configuration projects inside the lens's
// imager; nullopt if none within 250 mm of the skin does.
std::optional<CameraPlacement> FitCameraToFieldOfView(const LensModel& lens, const SensitivityGeometry& geometry,
                                                      const NeedleConfiguration& base,
                                                      const std::vector<NeedleConfiguration>& configs);

// The study's camera: options.camera, else the fit over the tilt curve at
// the base case. Throws std::invalid_argument if no placement sees it.
CameraPlacement StudyCameraPlacement(const LensModel& lens, const SensitivityOptions& options);

// The true marking edges of a configuration in the image frame, ordered
// from the one nearest the tip, the true target, and the distance from the
// target to the first edge (the tip at the target).
struct NeedleTruth {
  std::vector<Eigen::Vector3d> edges_image;
  Eigen::Vector3d target_image = Eigen::Vector3d::Zero();
  double target_to_first_edge_mm = 0;
};
NeedleTruth MakeNeedleTruth(const SensitivityGeometry& geometry, const NeedleConfiguration& base,
                            const NeedleConfiguration& config);

// One configuration: `trials` Monte-Carlo draws of edge noise sigma_px (0:
// one noiseless trial) with the calibration error applied (the tracker
// believes a rotated T_image_camera). Seeded: the same seed gives the same
// numbers.
SensitivityRow EvaluateConfiguration(const LensModel& lens, const SensitivityGeometry& geometry,
                                     const RigidTransform& T_image_camera, const NeedleConfiguration& base,
                                     const NeedleConfiguration& config, double sigma_px,
                                     const CalibrationError& error, int trials, std::uint64_t seed);

// All curves of Fig. 12 (a)-(e), in the order of the scenarios above.
std::vector<SensitivityRow> RunSensitivityStudy(const LensModel& lens, const SensitivityOptions& options);

// The tilt curve (options.tilts_deg at options.base, edge noise) with the
// camera given per configuration (fixed, or moving with the needle).
using CameraForConfiguration = std::function<RigidTransform(const NeedleConfiguration&)>;
std::vector<SensitivityRow> TiltCurve(const LensModel& lens, const SensitivityOptions& options,
                                      const CameraForConfiguration& camera);

// Every fixed placement on a grid (height 0-220 mm, elevation -80-220 mm)
// that sees all edges of the tilt curve with its farthest edge within
// max_distance_mm: how often each tilt has the least error, per error
// measure (intersection, line distance, tip).
struct PlacementSurvey {
  int placements = 0;
  std::vector<double> tilts_deg;
  std::vector<int> least_intersection, least_line_distance, least_tip;  // counts per tilt
  double least_ratio_last_to_others = 0;  // min over placements of err(last tilt) / min err(others), intersection
  // The smallest intersection error at the last tilt among the placements
  // where it is the least (infinity if none): a minimum or noise.
  double last_error_where_least_mm = 0;
};
PlacementSurvey SurveyCameraPlacements(const LensModel& lens, const SensitivityOptions& options,
                                       double max_distance_mm, double grid_mm);

// A 1 deg (options.calibration_error_deg) rotation error about the camera's
// axis `axis` (0 x, 1 y, 2 z) at a target of depth_mm (base tilt): the least
// intersection error over every placement (1 mm grid) that sees the base
// case's edges, with that placement.
struct PlacementError {
  double error_mm = 0;
  CameraPlacement placement;
};
PlacementError CalibrationErrorOverPlacements(const LensModel& lens, const SensitivityOptions& options, int axis,
                                              double depth_mm, CalibrationErrorPivot pivot);

// The paper's camera as the standard (pinhole) model of eq. (1): the
// NeedlePaperCamera's fx, fy, cx, cy without distortion, the model the
// paper's simulation used.
LensModel SensitivityPinholeCamera();

}  // namespace calbench
