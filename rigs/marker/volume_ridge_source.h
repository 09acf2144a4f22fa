// A RidgeSource (marker_twin.h) that measures the ridges the way the bench
// really would: per frame it renders the 3-D volume of the marker at the
// location, roll and shift the protocol asks for with the volume twin
// (rigs/ultrasound/volume_twin.h; the instrument carries the MarkerTwin's
// TRUE shape, so the manufacturing error is in the volumes, and the
// acoustic shift is whatever the imaging does to the ridge echoes: the
// MarkerTwin's analytic shift is not used) and keeps it, as a scanner
// records the turn (grey levels quantised to 8 bits, as a scanner's
// volumes are). Observe returns no ridges (all NaN): the turn is measured
// as a whole in FinishTurn, by the marker tracker's turn tracking
// (libcal/marker/turn_tracking.h: one shaft axis for the turn from every
// volume's segmentation, the ridges detected on it and tracked by the pose
// filter with the roll axis' readings, jumps and tentative frames
// excluded). A ridge it cannot find is NaN (the whole frame when the
// detection fails or the filter excludes it).
//
// Positions along the shaft are reported from where the turn's axis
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
// tip is known on the bench (the robot holds it), and orients z_A. Frames
// are timed at the probe's volume rate.
//
// Deterministic per key: the electronic noise is keyed to the frame key, the
// speckle is fixed in the instrument (so the same pose gives the same
// speckle, as on a real bench), and a turn is measured from its own frames
// only, so a resumed run (which records a location again from its start)
// measures the same frames.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "libcal/marker/pose_solve.h"
#include "libcal/marker/ridge_detection.h"
#include "libcal/marker/shaft_segmentation.h"
#include "libcal/marker/turn_tracking.h"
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
  // The bench's prior on the ridges while the turn's track has not started
  // (TurnTrackingOptions::initial_ridges): the robot put the marker's
  // reference point on y = 0, so ridge i is near its mean position over the
  // turn from there (the marker's unknown offset on the shaft is a mm or
  // two); it tells the true combination from one a ridge spacing off,
  // which the shape alone cannot (an n = 3 marker allows it). Sigma and
  // search margin (mm).
  double prior_sigma_mm = 2;
  double prior_margin_mm = 5;
  // The rest of the turn tracking (axis consensus, filter, confirmation);
  // its segmentation, detection and max residual are the fields above.
  TurnTrackingOptions tracking;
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
  // Renders and keeps the frame's volume; the ridges are all NaN (measured
  // in FinishTurn). A frame at another location than the kept ones starts
  // a new turn.
  RidgeObservation Observe(const MarkerLocation& where, double true_theta, double true_t, uint64_t key) override;
  // Tracks the kept volumes (TrackTurn) and sets the frames' l. Throws
  // DeviceError naming the source when the recording's frame count is not
  // the number of volumes observed since the turn began.
  void FinishTurn(LocationRecording& recording) override;
  // The volume the source images for that frame (its box about the
  // location, noise keyed to key), unmeasured: for a bench that keeps the
  // volumes it images (marker_protocol.h keep_volumes).
  SimulatedVolume Render(const MarkerLocation& where, double true_theta, double true_t, uint64_t key);
  double stated_ridge_noise_mm() const override { return config_.stated_ridge_noise_mm; }
  const VolumeRidgeSourceConfig& config() const { return config_; }
  // The last finished turn's per-frame outcome (axis, statuses), for tests
  // and reports; empty before the first.
  const std::optional<TurnTrack>& last_turn() const { return last_turn_; }

  // The marker pose the source renders for a frame (ground truth, tests).
  static RigidTransform MarkerPoseAt(const VolumeTwin& twin, const MarkerLocation& where, double theta, double t);
  // The direction toward the tip of a location's shaft (shaft_placement.h).
  static Eigen::Vector3d ShaftDirection(const MarkerLocation& where);

 private:
  const VolumeTwin& TwinAt(const MarkerLocation& where);
  void on_activate() override;

  std::shared_ptr<const MarkerTwin> twin_;
  VolumeRidgeSourceConfig config_;
  PoseSolver solver_;

  double marker_middle_ = 0;  // mm along the shaft from l = 0
  Eigen::VectorXd mean_ridges_;  // the design's f_i averaged over the turn
  std::optional<MarkerLocation> twin_where_;
  std::unique_ptr<VolumeTwin> volume_twin_;
  // The turn being recorded: its location, first key, grid and volumes.
  std::optional<MarkerLocation> turn_where_;
  uint64_t turn_key_ = 0;
  Volume turn_grid_;  // size, spacing, origin (no data)
  std::vector<std::vector<uint8_t>> turn_volumes_;
  std::optional<TurnTrack> last_turn_;
};

}  // namespace calbench::rigs
