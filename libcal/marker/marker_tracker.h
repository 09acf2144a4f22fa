// The marker tracker (Stoll, Ren, Dupont 2012, Section IV-A): per volume,
// shaft segmentation (T_im_A, shaft_segmentation.h), ridge detection and the
// theta/t solve (T_A_M, ridge_detection.h), the marker pose
// T_im_M = T_im_A T_A_M(theta, t) (eq. 1), and the constant-velocity
// Kalman filter with its innovation threshold (pose_filter.h), whose
// prediction narrows the next volume's search (the segmentation's region
// about the predicted axis, the detection's predicted ridges).
//
// Frame A is the one of libcal/ultrasound/volume.h (ShaftFrameA: y_A from
// the axis towards the apex, the twin's and the marker frame's convention),
// as the segmentation gives it: the roll theta of the solve is measured
// from it; the filtered pose's frame A is rebuilt from the filtered axis.
//
// With a marker-shape calibration (shape_calibration.h) the solve uses the
// corrected shape f* = f + c at the marker's location (method 1 of Section
// IV-B): a fixed-point iteration theta_{k+1} = solve(l - c(theta_k)) with
// the nominal solver (its global search picks the branch), then Newton on
// || (l - f*(theta))_perp || with f* itself, which gives the exact
// minimiser (marker_tracker_test compares it with a solver built for f*)
// without building a new solver (0.1 s) per location.
//
// A volume that cannot be measured is a named per-volume result, never an
// exception, so that a run goes on: wrong size or spacing against the
// expected geometry (the probe's, else the first volume's), no shaft, too
// few ridges (or none spaced as the shape allows), the marker outside the
// volume. The filter then coasts; after PoseFilterOptions::lost_after such
// volumes the track is lost. The pose of a volume is given only when that
// volume was measured: a coasted or lost volume has none (never a silent
// stale pose).
#pragma once

#include <Eigen/Core>

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "libcal/marker/marker_shape.h"
#include "libcal/marker/pose_filter.h"
#include "libcal/marker/pose_solve.h"
#include "libcal/marker/ridge_detection.h"
#include "libcal/marker/shaft_segmentation.h"
#include "libcal/marker/shape_calibration.h"
#include "libcal/ultrasound/volume.h"

namespace calbench {

// What the tracker expects of every volume: the probe's grid (size all 0:
// the first volume's), and the apex that fixes frame A.
struct VolumeGeometry {
  std::array<int, 3> size{0, 0, 0};
  Eigen::Vector3d spacing = Eigen::Vector3d::Ones();
  Eigen::Vector3d apex = Eigen::Vector3d::Zero();
};

struct MarkerTrackerOptions {
  ShaftSegmentationOptions segmentation;  // its apex is set from VolumeGeometry
  RidgeDetectionOptions detection;
  PoseFilterOptions filter;
  // A spacing differing by more than this fraction is the wrong spacing
  // (MetaImage headers carry ~6 significant digits; a scanner's depth or
  // zoom change alters it by percent).
  double spacing_tolerance = 1e-4;
  // The segmentation's search cylinder about the predicted axis: the
  // filter's position_radius_mm plus the shaft's radius and the PSF, at
  // least this (the paper: +-5 voxels, ~1.5-2 mm, at 28 volumes/s; 6 mm
  // also covers the axis' angular uncertainty along a 40 mm shaft).
  double min_search_radius_mm = 6;
  double shaft_radius_mm = 1.5;
  // The predicted ridges' sigma is never taken below this (the detection's
  // distance weight must not forbid a ridge a PSF width away).
  double min_ridge_sigma_mm = 0.5;
  // How far beyond the predicted ridges the detection looks (mm along the
  // shaft): a marker length (the paper's 10 mm), so that a jump the
  // innovation threshold should flag is found and flagged, not coasted
  // through as "too few ridges" until the track is lost.
  double ridge_search_margin_mm = 10;
  // A solve residual above this means the ridges found are not the marker
  // (speckle on the bare shaft, another instrument): on the twin the true
  // ridges leave 0.03-0.12 mm (ridge noise ~0.1 mm, one degree of freedom
  // off the curve for n = 3), a marker pushed out of the volume leaves
  // speckle triples at 0.4-0.6 mm. A marker whose manufacturing error
  // exceeds this needs its shape calibration (the corrected shape's
  // residual is back at the noise), or a larger value.
  double max_residual_mm = 0.3;
  // A track is tentative until this many measurements after its start (or
  // re-initialisation) have passed the gate: right after a start the
  // velocity is unknown and the gate is wide (a few mm), so a wrong ridge
  // combination one ridge spacing off (n = 3 markers allow it) can pass
  // once; two predictions confirmed by measurements narrow it to the
  // measurement noise.
  int confirm_after = 2;
  // Fixed-point iterations of the corrected solve (stops at 1e-9 rad).
  int corrected_solve_iterations = 20;
};

// The per-volume outcome. kOk and kJump carry a pose; the others name why
// there is none.
enum class TrackStatus {
  kOk,             // measured and fused (or the first measurement of a track)
  kJump,           // measured, beyond the innovation threshold: the filter restarted at it
  kWrongSize,      // voxel counts differ from the expected geometry
  kWrongSpacing,   // voxel spacing differs from the expected geometry
  kNoShaft,        // segmentation found no shaft (status in detail)
  kMarkerOutside,  // the shaft is seen but the marker's part of it is not in the volume
  kTooFewRidges,   // fewer ridge candidates than the shape has, or none spaced as it allows
  kShapeMismatch,  // ridges found, but the shape cannot produce them (solve residual too large)
  kUnreadable,     // the volume could not be read (set by the caller that reads files)
};
const char* ToString(TrackStatus status);

// The measurement of one volume (before the filter).
struct MarkerMeasurement {
  RigidTransform T_im_A;
  RigidTransform T_im_M;
  Eigen::VectorXd l;     // ridge positions along z_A (mm)
  PoseSolution solve;    // theta, t (with the calibration's correction, if any)
  PoseSolution nominal;  // the nominal shape's solve
  bool ambiguous = false;
  MarkerLocation where;  // (x, z, phi) of the shaft, as the shape calibration's locations
  PoseVector pose;       // eq. 37's x, y, z, phi, psi, theta
};

struct TrackedVolume {
  int index = 0;
  double time_s = 0;
  std::string source;
  TrackStatus status = TrackStatus::kNoShaft;
  std::string detail;  // why, naming the source and what was found; empty for kOk
  FilterStatus filter = FilterStatus::kLost;
  bool lost() const { return filter == FilterStatus::kLost; }
  double mahalanobis2 = 0;  // NaN without prediction or measurement
  // The pose belongs to a track not yet confirmed (confirm_after): use it
  // with care (the first volumes, and those right after a jump).
  bool tentative = false;

  std::optional<MarkerMeasurement> measured;
  // The filtered pose (kOk, kJump only), as T_im_M and eq. 37's parameters.
  std::optional<RigidTransform> T_im_M;
  std::optional<PoseVector> pose;
  PoseMatrix pose_covariance = PoseMatrix::Zero();
  double theta = 0;  // the filtered roll and shift along the filtered axis (kOk, kJump)
  double t = 0;

  // For a report (Fig. 17b): the segmentation and the detection's slice.
  std::optional<ShaftSegmentation> segmentation;
  std::optional<RidgeDetection> detection;
};

// The location (x, z, phi) of a shaft axis as the marker-shape calibration
// records it (rigs/marker/shaft_placement.h): (x, z) where the axis crosses
// the image plane y = 0, phi = atan2(d_z, d_y) its pitch out of the
// elevation direction towards depth. An axis parallel to y = 0 has no
// crossing: then (x, z) of `point` (the marker).
MarkerLocation ShaftLocation(const Eigen::Vector3d& point, const Eigen::Vector3d& direction);

class MarkerTracker {
 public:
  // Throws MarkerDesignError for a shape without a unique solve.
  MarkerTracker(MarkerShape nominal, VolumeGeometry expected, const MarkerTrackerOptions& options = {});
  // With the marker-shape calibration (its nominal shape is the solver's).
  MarkerTracker(ShapeCalibration calibration, VolumeGeometry expected, const MarkerTrackerOptions& options = {});

  // One volume at time_s (increasing). Keeps the report data (segmentation
  // and slice) only when keep_images.
  TrackedVolume Track(const Volume& volume, double time_s, const std::string& source, bool keep_images = false);
  // A volume that could not be read: the filter coasts, the result says why.
  TrackedVolume Skip(double time_s, const std::string& source, TrackStatus status, const std::string& detail);

  // theta, t for ridge positions l at a location: the nominal solve, or
  // method 1's corrected solve when a calibration is loaded.
  PoseSolution Solve(const Eigen::VectorXd& l, const MarkerLocation& where) const;

  const MarkerShape& shape() const { return solver_.shape(); }
  const std::optional<ShapeCalibration>& calibration() const { return calibration_; }
  const VolumeGeometry& expected() const { return expected_; }
  const PoseFilter& filter() const { return filter_; }

 private:
  MarkerTracker(PoseSolver solver, std::optional<ShapeCalibration> calibration, VolumeGeometry expected,
                const MarkerTrackerOptions& options);
  // kOk when the volume fits the expected geometry (adopting the first's).
  TrackStatus CheckGeometry(const Volume& volume, std::string& detail);
  TrackedVolume Coast(TrackedVolume result);

  PoseSolver solver_;
  std::optional<ShapeCalibration> calibration_;
  VolumeGeometry expected_;
  MarkerTrackerOptions options_;
  PoseFilter filter_;
  int next_index_ = 0;
  int confirmed_ = 0;  // measurements accepted since the track's start
};

// For cal-marker calibrate from volumes: the frames of one calibration
// location as LocationRecording (shape_calibration.h) from the volumes
// tracked there, in recording order: each volume's measured ridge positions
// (all NaN for a volume without a measurement), the encoder's roll of that
// volume and the shaft's displacement t relative to the location (0 when
// the marker turns in place). ridges: the shape's n. Throws
// std::invalid_argument when the sizes differ.
LocationRecording RecordingFromTrack(const MarkerLocation& where, const std::vector<TrackedVolume>& volumes,
                                     const std::vector<double>& encoder_theta, const std::vector<double>& shaft_t,
                                     int ridges);

}  // namespace calbench
