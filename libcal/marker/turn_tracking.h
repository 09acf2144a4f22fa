// Marker shape calibration from volumes (issue 13): the volumes recorded
// while the marker turns at one calibration location, with the roll axis'
// readings, turned into the ridge frames the shape calibration takes
// (LocationRecording, shape_calibration.h / ridge_recording.h).
//
// Detecting each volume on its own (MarkerTracker's per-volume steps
// without a prediction) finds a marker in about half the volumes at depth
// and a wrong ridge combination (one spacing off, which an n = 3 marker
// allows) in a sixth of those. A turn is more than a sequence of unrelated
// volumes, and TrackTurn uses what it knows:
//
// 1. The shaft does not move while the marker turns about it: the volumes
//    are segmented (SegmentShaft, full search; every axis_stride-th), and
//    one axis is estimated from all of them, robustly: the segmented axis that most others agree
//    with (direction within axis_inlier_deg, line within axis_inlier_mm at
//    the marker), then the mean of those agreeing (its error falls as the
//    square root of their number). A turn whose axes do not agree (fewer
//    than min_axis_frames) has no track (TurnTrack::reason).
// 2. The ridges are detected on that fixed axis (DetectRidges; its surface
//    refinement per volume, the ridges re-expressed along the fixed axis),
//    and tracked with the pose filter (pose_filter.h): the marker pose
//    [x, y, z, phi, psi, theta - encoder]. The roll axis' reading gives
//    the roll's increments, so what the filter tracks is the marker's roll
//    relative to the encoder (the mount's, constant during a turn), and its
//    prediction plus the next reading is the predicted roll: the ridges
//    predicted from it (and the known t) select the combination the
//    detection takes (RidgePrediction).
// 3. Frames the filter flags are excluded (NaN in the recording): a jump
//    (beyond the innovation gate, or off the anchor's roll and shift: a
//    combination one spacing off is ~0.7 rad of roll or a spacing of t
//    away); so are detections the shape fits worse than max_residual_mm.
//    The anchor confirms the track, so its first measurements are used
//    (not tentative, as a free-hand track's are), and the filter's model
//    is the turn's: the roll relative to the encoder is the mount's,
//    constant but for the axis' backlash (roll_offset_*), so a few noisy
//    rolls in a row do not carry its prediction off the track.
//    Such a frame's candidates near the predicted ridges are still
//    recorded, ridge by ridge (kPartial, min_partial_ridges).
// 4. The used frames' refined axes (the detection moves PCA's axis from the
//    echoing top of the shaft to its centre) averaged give the axis the
//    ridges are finally measured along.
//
// Positions l are measured along the fixed axis from where it crosses the
// image plane y = 0 (the location's reference point, ShaftLocation), the
// same point in every frame of the turn; frames whose volume cannot be
// read or whose ridges are not found on the fixed axis are named per frame
// and NaN, and the turn goes on (a frame whose own segmentation failed is
// still measured on the turn's axis).
//
// libcal: no printing, no global state; deterministic for given volumes.
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "libcal/marker/marker_tracker.h"
#include "libcal/marker/pose_filter.h"
#include "libcal/marker/pose_solve.h"
#include "libcal/marker/ridge_detection.h"
#include "libcal/marker/shaft_segmentation.h"
#include "libcal/marker/shape_calibration.h"
#include "libcal/ultrasound/volume.h"

namespace calbench {

// What is known of a frame besides its volume.
struct TurnReading {
  double time_s = 0;         // when the volume was taken (s, increasing)
  double encoder_theta = 0;  // the roll axis' reading (rad, unwrapped over the turn)
  double t = 0;              // shaft displacement relative to the location (mm; 0 turning in place)
};

// Reads frame k's volume. It is called up to three times per frame
// (segmentation, detection on the turn's axis, detection again with the
// track's prediction); an exception (a file that cannot be read)
// makes that frame kUnreadable with its message, and the turn goes on.
using TurnVolumeReader = std::function<Volume(std::size_t frame)>;

struct TurnTrackingOptions {
  // Segmentation (its apex is the geometry's; tip_direction orients z_A
  // when given), detection, filter and max_residual_mm as
  // the tracker's (marker_tracker.h).
  MarkerTrackerOptions tracker;
  // A segmented axis agrees with another when their directions are within
  // axis_inlier_deg and each passes within axis_inlier_mm of the other's
  // point at the volume's centre (the twin's segmentation: 0.2-0.5 deg,
  // origin within the shaft radius).
  double axis_inlier_deg = 2;
  double axis_inlier_mm = 1.5;
  int min_axis_frames = 3;
  // The turn's roll relative to the encoder is the one most first
  // detections agree with; at least this fraction of the frames (and
  // min_axis_frames) must: a marker in view is found on its own in about
  // half the frames at depth, most of them right (the volume bench: 25-60
  // of 97), while speckle on a bare shaft agrees by chance (the roll window,
  // +-0.43 rad, is 14 % of a turn) in a few.
  double min_anchor_fraction = 0.2;
  // Every axis_stride-th volume is segmented for the turn's axis: the mean
  // of ~25 segmentations (0.2-0.5 deg each) is within ~0.1 deg, and the
  // detections refine it (refine_once); each costs more than a detection.
  int axis_stride = 4;
  // The ridges expected (along the fixed axis from its y = 0 crossing)
  // while the filter has no track: a bench's prior (the design's mean
  // positions over the turn), or none.
  std::optional<RidgePrediction> initial_ridges;
  // Frames between a coasting track and its loss: the filter tracks the
  // roll relative to the encoder, which stays put while the detection
  // misses frames, so a turn keeps its track much longer than a free-hand
  // sequence (the tracker's lost_after).
  int lost_after = 24;
  // The filter's model of the roll relative to the encoder (the state it
  // tracks as theta): the mount's, which moves only by the roll axis'
  // backlash (the bench's: 0.002 rad) during a turn, so its acceleration
  // (rad/s^2, 1 sigma) and initial rate (rad/s) are small; the free-hand
  // model's (pose_filter.h: 2 rad/s^2, 2 rad/s) lets the tracker's
  // per-frame roll noise at depth (0.15-0.25 rad) move the prediction by
  // tenths of a radian within a few frames, and measurements on the track
  // fail the gate.
  double roll_offset_acceleration_sigma_rad_s2 = 0.05;
  double roll_offset_rate_sigma_rad_s = 0.05;
  // How far beyond the predicted ridges the detection looks (mm, at least
  // 3 sigma of the prediction): the tracker looks a marker length beyond
  // (ridge_search_margin_mm) to catch a jump; in a turn the marker does not
  // move, and every candidate beyond the prediction's reach only offers a
  // combination one spacing off.
  double search_margin_mm = 1.5;
  // A detection whose shift t (less the reading's) is further than this
  // from the turn's is a combination one ridge off (it moves t by a ridge
  // spacing, s = 2 mm on the paper's markers, and leaves the roll nearly
  // right): half the spacing.
  double shift_window_mm = 1;
  // With the track's prediction, candidates need only protrude this far
  // (at most the detection's min_height_mm): the prediction, not the
  // height, tells a ridge from a speckle bump then.
  double tracked_min_height_mm = 0.08;
  // A frame the detection misses or gets wrong (a ridge lost in the
  // speckle, a spurious candidate one spacing off) still shows most ridges
  // among its candidates: each candidate within shift_window_mm of a ridge
  // the track predicts is that ridge (kPartial: the others NaN), when at
  // least this many are (the shape calibration takes ridges one by one, and
  // its robust fit rejects a speckle bump taken for one).
  int min_partial_ridges = 2;
  // Detect on the mean of the first detections' refined axes, not refining
  // each frame's again (RidgeDetectionOptions::surface_radius_mm).
  bool refine_once = true;
  // With refine_once, the first detections (for the roll's anchor and the
  // refined axis) take every anchor_stride-th frame only.
  int anchor_stride = 2;
};

enum class TurnFrameStatus {
  kUsed,           // measured, confirmed by the filter: in the recording
  kPartial,        // off the track, but some ridges are among its candidates at the prediction: those recorded
  kUnreadable,     // the reader threw
  kWrongGeometry,  // size or spacing differ from the first volume's
  kNotDetected,    // the ridge detection on the fixed axis failed (RidgeStatus in detail)
  kShapeMismatch,  // ridges found, but the shape fits them worse than max_residual_mm
  kJump,           // beyond the filter's innovation gate, or off the anchor's track
};
const char* ToString(TurnFrameStatus status);

struct TurnFrame {
  TurnFrameStatus status = TurnFrameStatus::kNotDetected;
  std::string detail;     // empty for kUsed
  bool axis_inlier = false;  // the frame's segmented axis agreed with the turn's
  Eigen::VectorXd l;      // detected ridges along the fixed axis (mm; empty when not detected)
  PoseSolution solve;     // the nominal solve of l (when detected)
  double roll_offset = 0; // solve.theta - encoder_theta, wrapped (when detected)
  FilterStatus filter = FilterStatus::kLost;
  double mahalanobis2 = 0;
};

struct TurnTrack {
  bool ok() const { return reason.empty(); }
  std::string reason;  // why the turn has no track (no agreeing axes or rolls), naming the counts

  // The frames as the shape calibration takes them: the caller's location,
  // the encoder's theta and t, l of kUsed frames (NaN otherwise).
  LocationRecording recording;
  // The location as the fixed axis gives it (ShaftLocation).
  MarkerLocation measured_where;
  // Frame A of the turn's axis (in the first readable volume's box): the
  // mean of the used frames' refined axes (RidgeDetection::frame), or the
  // segmentations' consensus when none is used; l is measured along it.
  ShaftFrame axis;
  int axis_frames = 0;   // segmented axes that entered the consensus
  std::vector<TurnFrame> frames;
  int Count(TurnFrameStatus status) const;
};

// The turn at location `where` (recorded as given) from readings.size()
// volumes. geometry: the apex (frame A's y_A); size all 0 takes the first
// readable volume's grid. Throws std::invalid_argument when readings are
// empty or their times do not increase.
TurnTrack TrackTurn(const PoseSolver& solver, const MarkerLocation& where, const std::vector<TurnReading>& readings,
                    const TurnVolumeReader& read_volume, const VolumeGeometry& geometry,
                    const TurnTrackingOptions& options = {});

}  // namespace calbench
