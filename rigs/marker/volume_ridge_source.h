// A RidgeSource (marker_twin.h) that measures the ridges the way the bench
// really would: per frame it renders the 3-D volume of the marker at the
// location, roll and shift the protocol asks for with the volume twin
// (rigs/ultrasound/volume_twin.h; the instrument carries the MarkerTwin's
// TRUE shape, so the manufacturing error is in the volumes, and the
// acoustic shift is whatever the imaging does to the ridge echoes: the
// MarkerTwin's analytic shift is not used), and runs the marker tracker's
// shaft segmentation and ridge detection on it (libcal/marker:
// SegmentShaft, DetectRidges). A ridge it cannot find is NaN (the whole
// frame when the detection fails).
//
// Positions along the shaft are reported from where the DETECTED axis
// crosses the image plane y = 0 (the location's reference point,
// shaft_placement.h), so l = f_true(theta) + t + imaging shift + tracker
// error, as the ridge-level model's l; frame A's own origin (where the axis
// enters the volume) moves with the location and the pitch.
//
// The volume is the probe's scan-converted grid cut to a box of roi_voxels
// centred on the marker at the location (the middle of the design's ridge
// range along the shaft from the reference point; a scanner's zoom box): the
// apex, the field of view and the depth-dependent PSF stay the probe's, and
// a render costs ~40 % of the full grid's. The shaft's direction toward the
// tip is known on the bench (the robot holds it), and orients z_A.
//
// Deterministic per key: the electronic noise is keyed to the frame key, the
// speckle is fixed in the instrument (so the same pose gives the same
// speckle, as on a real bench), and each frame is measured on its own (no
// filter), so a resumed run measures the same frames.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "libcal/marker/pose_solve.h"
#include "libcal/marker/ridge_detection.h"
#include "libcal/marker/shaft_segmentation.h"
#include "rigs/marker/marker_twin.h"
#include "rigs/ultrasound/volume_twin.h"

namespace calbench::rigs {

struct VolumeRidgeSourceConfig {
  VolumeProbe probe;                      // its size and origin are replaced by the box below
  std::array<int, 3> roi_voxels{80, 48, 96};
  MarkedInstrument instrument;            // its shape must be the MarkerTwin's true shape (the source sets it)
  VolumeScanSettings scan;
  ShaftSegmentationOptions segmentation;  // apex and tip direction are set per location
  RidgeDetectionOptions detection;
  // Ridges the nominal shape fits worse than this are not the marker (a
  // wrong combination; the tracker's MarkerTrackerOptions::max_residual_mm
  // is 0.3 mm; a bit more here, as the manufacturing error is not yet
  // calibrated).
  double max_residual_mm = 0.4;
  // The bench's prior on the ridges (see Observe): each ridge's mean
  // position over the turn, with this sigma and search margin (mm).
  double prior_sigma_mm = 2;
  double prior_margin_mm = 5;
  // What the recording states as the ridge noise (the tracker's ridge
  // error on the twin, ridge_detection.h: ~0.15-0.2 mm).
  double stated_ridge_noise_mm = 0.15;
};

// The tracker settings that work on the twin (apps/track-marker's
// defaults): candidates protruding >= 0.15 mm, the sleeve's 1.7 mm radius;
// the paper's instrument carrying twin's true shape.
VolumeRidgeSourceConfig DefaultVolumeRidgeSourceConfig(VolumeProbe probe, const MarkerTwin& twin);

class VolumeRidgeSource final : public RidgeSource {
 public:
  // Throws DeviceError naming the source for a box outside 8..512 voxels
  // per axis, std::invalid_argument (from the twin) for a bad setting.
  VolumeRidgeSource(std::string name, std::shared_ptr<const MarkerTwin> twin, VolumeRidgeSourceConfig config);
  ~VolumeRidgeSource() override;
  RidgeObservation Observe(const MarkerLocation& where, double true_theta, double true_t, uint64_t key) override;
  // The volume the source images for that frame (its box about the
  // location, noise keyed to key), unmeasured: for a bench that keeps the
  // volumes it images (marker_protocol.h keep_volumes).
  SimulatedVolume Render(const MarkerLocation& where, double true_theta, double true_t, uint64_t key);
  double stated_ridge_noise_mm() const override { return config_.stated_ridge_noise_mm; }
  const VolumeRidgeSourceConfig& config() const { return config_; }

  // The marker pose the source renders for a frame (ground truth, tests).
  static RigidTransform MarkerPoseAt(const VolumeTwin& twin, const MarkerLocation& where, double theta, double t);
  // The direction toward the tip of a location's shaft (shaft_placement.h).
  static Eigen::Vector3d ShaftDirection(const MarkerLocation& where);

 private:
  const VolumeTwin& TwinAt(const MarkerLocation& where);

  std::shared_ptr<const MarkerTwin> twin_;
  VolumeRidgeSourceConfig config_;
  PoseSolver solver_;
  static double CrossingOfPlaneY0(const ShaftFrame& frame);

  double marker_middle_ = 0;  // mm along the shaft from l = 0
  Eigen::VectorXd mean_ridges_;  // the design's f_i averaged over the turn
  std::optional<MarkerLocation> twin_where_;
  std::unique_ptr<VolumeTwin> volume_twin_;
};

}  // namespace calbench::rigs
