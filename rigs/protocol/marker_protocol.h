// The marker shape-calibration bench and its protocol (issue 12, point 5;
// Stoll, Ren, Dupont 2012, Section IV-B): a robot puts the instrument's
// shaft at each calibration location (x, z, phi) in the image volume, a
// rotary axis on its wrist turns the marker about the shaft through >= 2
// full turns, and every frame records the roll from the axis (its step
// count, quantised to one motor step: the reading; the carriage's true
// angle, with backlash and jitter, is the truth) and the ridge positions
// the ultrasound measures (rigs/marker: RidgeSource). Then the held-out
// locations for validation, same way.
//
// Locations: the paper's 15 (pitch 30, 45, 60 deg x the five (x, z) points
// (0, 50), (-15, 35), (15, 35), (-15, 65), (15, 65) mm), then
// `validation_locations` random (x, z, phi) inside the region the 15 span
// (x in [-15, 15], z in [35, 65] mm, phi in [30, 60] deg; drawn from
// validation_seed).
//
// A run folder:
//
//   <run>/run.jsonl                 the run log (rigs/protocol/run_log.h): one
//                                   sample per location (tags {set, index,
//                                   x, z, phi}; "measured" = frames recorded)
//   <run>/locations/<set>-NN.json   one location's frames, a ridge recording
//                                   (libcal/marker/ridge_recording.h) holding
//                                   that one location; written atomically
//                                   before its sample is logged
//   <run>/volumes/<set>-NN/         with keep_volumes (the volume-twin ridge
//                                   backend): the location's volumes, one
//                                   compressed 8-bit MetaImage per frame, and
//                                   manifest.json (libcal/marker/
//                                   volume_recording.h); the location's ridge
//                                   frames are then the turn tracker's over
//                                   exactly those volumes, as `cal-marker
//                                   calibrate --volumes` computes them
//   <run>/ridges.json               the ridge recording of every complete
//                                   location (calibration, then validation),
//                                   rebuilt from the log at the end of every
//                                   process, also after a failure: what
//                                   `cal-marker calibrate --recording` reads
//
// Steps: home the roll axis, then per location a checkpoint (a safe place
// to pause), a move of the roll axis to the start angle and one acquire
// step that places the shaft and turns the marker frame by frame. The
// frames' noise is keyed to (step, frame), so a run killed at any moment and
// resumed records the same frames (up to the robot's repeatability, which
// the robot twin draws per move). A device that fails (robot, roll axis,
// ridge source that stops answering) ends the run with status failed and a
// message naming it; every location recorded before is kept.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libcal/marker/ridge_recording.h"
#include "rigs/marker/marker_twin.h"
#include "rigs/marker/shaft_placement.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/protocol.h"
#include "rigs/protocol/runner.h"

namespace calbench::rigs {

struct MarkerParams {
  double turns = 3;              // per calibration location, >= 2
  int frames_per_turn = 120;     // frames per turn (roll step 2 pi / frames_per_turn)
  double validation_turns = 1;   // per held-out location, >= 1
  int validation_locations = 20;
  uint64_t validation_seed = 23;
  double start_angle = 0.1;      // roll axis position (rad) where each location starts
  double speed = 0;              // roll speed, rad/s (0 = axis maximum)
  // Keep the volumes imaged (<run>/volumes; the volume-twin backend only)
  // and measure each location's ridges by tracking its turn in them
  // (turn_tracking.h) instead of frame by frame. Optional in a file.
  bool keep_volumes = false;
};
nlohmann::json ToJson(const MarkerParams& p);
// Throws std::invalid_argument naming the field.
MarkerParams MarkerParamsFromJson(const nlohmann::json& j);

// The held-out locations of params (the calibration locations are
// PaperMarkerLocations(), rigs/marker/shaft_placement.h).
std::vector<MarkerLocation> HeldOutMarkerLocations(const MarkerParams& params);

// The marker section of a bench file, beside its "devices":
//
//   "marker": {
//     "shape": "stoll2012-example2",      fixtures/markers id: the design
//     "robot": "marker_robot",            a robot of "devices" (sim)
//     "roll_axis": "marker_roll",         a rotary_axis of "devices" (sim)
//     "T_base_image": {"rotation_vector": [..], "translation": [..]},
//     "T_wrist_shaft": {"rotation_vector": [..], "translation": [..]},
//     "marker_offset_mm": 1.5,            the marker centre along the shaft
//                                         from the tool point (unknown to the
//                                         calibration: the recorded t is 0)
//     "twin": {"seed": 7, "manufacturing_peak_mm": 0.3, "acoustic_peak_mm": 0.2},
//     "ridges": {"name": "ridge_volume", "backend": "sim",
//                "ridge_noise_mm": 0.1, "axis_noise_rad": 0.01,
//                "sleeve_radius_mm": 1.2, "seed": 5,
//                "sim": {"absent": false, "stop_answering_after": 0, "dropout": 0}},
//     "acquisition": {MarkerParams fields, each optional}
//   }
//
// or, measured in volumes (rigs/marker/volume_ridge_source.h; the twin's
// analytic acoustic shift is then not used, the imaging makes its own):
//     "ridges": {"name": "ridge_volume", "backend": "volume-twin",
//                "volume_twin": {"probe": "x4-volume", "depth_mm": 90,
//                                "roi_voxels": [40, 48, 96], ...}}
//
// A device named here that the bench does not have or that is of the
// wrong type, a backend other than "sim" or "volume-twin" (no real
// ultrasound ridge source yet), or a configured but absent device (robot, ridge source) are errors
// naming the file and JSON path.
struct MarkerRig {
  Bench bench;
  std::string robot, roll_axis;
  std::string shape_id;
  std::filesystem::path shape_file;
  ShaftPlacement placement;
  double marker_offset_mm = 0;
  std::shared_ptr<const MarkerTwin> twin;
  std::shared_ptr<RidgeSource> ridges;
  MarkerParams acquisition;  // the bench's default protocol parameters

  // Ground truth (tests): where the shaft truly is (from the robot twin's
  // true pose), the marker centre's true displacement along it, and the
  // true roll (the roll axis carriage).
  MarkerLocation TrueLocation(double* t) const;
  double TrueRoll() const;
};

// Loads a bench file with a "marker" section; shapes from
// <fixtures_root>/markers. Throws BenchError naming the file and path.
MarkerRig LoadMarkerRig(const std::filesystem::path& bench_file, const std::filesystem::path& fixtures_root);
MarkerRig LoadMarkerRigJson(const nlohmann::json& j, const std::string& source,
                            const std::filesystem::path& fixtures_root);

// Name of the device the protocol's acquire steps address.
inline constexpr const char* kMarkerTurnDevice = "marker_turns";

// home, then per location: checkpoint, move to start_angle, acquire (tags
// {set: "calibration" | "validation", index, x, z, phi}). Throws
// std::invalid_argument when the turns do not fit the roll axis' soft
// limits (naming them) or a parameter is out of range.
Protocol MakeMarkerProtocol(const MarkerParams& params, const std::string& roll_axis, const Axis& axis);

// Called after each location with a line such as
// "calibration location 3/15 (x -15, z 35, phi 30 deg): 360 frames"
// (with keep_volumes also the frames the turn tracker used).
using MarkerProgress = std::function<void(const std::string& line)>;

// Starts a run into run_dir (created; must not hold a run log) or continues
// one. info's bench_sha256 should be rig.bench.sha256 (a resume on a
// changed bench file is refused); info.operator_name and bench_file go into
// the recording's provenance (tool "calbench marker bench"). Throws
// ProtocolError before anything moves when the protocol cannot run (also
// keep_volumes without the volume-twin ridge backend).
RunResult StartMarkerRun(MarkerRig& rig, const MarkerParams& params, const std::filesystem::path& run_dir,
                         const RunInfo& info, RunControl& control, const MarkerProgress& progress = {});
RunResult ResumeMarkerRun(MarkerRig& rig, const MarkerParams& params, const std::filesystem::path& run_dir,
                          const RunInfo& info, RunControl& control, const MarkerProgress& progress = {});

// The parameters a run folder's log was started with.
MarkerParams MarkerParamsFromRun(const std::filesystem::path& run_dir);

std::filesystem::path MarkerRunLog(const std::filesystem::path& run_dir);        // <run>/run.jsonl
std::filesystem::path MarkerRunRecording(const std::filesystem::path& run_dir);  // <run>/ridges.json
std::filesystem::path MarkerRunVolumes(const std::filesystem::path& run_dir);    // <run>/volumes

// Rebuilds <run>/ridges.json from the log and the location files (only the
// locations the log records, in protocol order) and returns it.
RidgeRecording WriteMarkerRecording(const std::filesystem::path& run_dir);

}  // namespace calbench::rigs
