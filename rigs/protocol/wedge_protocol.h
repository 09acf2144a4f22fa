// Stage-driven acquisition for the multi-wedge ultrasound calibration
// (issue 11, point 5): a linear stage steps the probe (or the phantom) past
// N positions; at each one the run moves, settles and acquires a B-mode
// frame with its RF lines and the tracker's poses of the probe's body and of
// the phantom's target, written to a run folder:
//
//   <run>/run.jsonl               the run log (rigs/protocol/run_log.h); one
//                                 sample record per frame (step, commanded
//                                 stage position, "measured" = the stage
//                                 position as the tracker sees it, tags
//                                 {index, nominal})
//   <run>/frames/frame-NNN.png    8-bit B-mode image (NNN = position index)
//   <run>/frames/frame-NNN.rf.mha RF lines, MetaImage (MET_FLOAT, little
//                                 endian, inline data), DimSize = samples
//                                 lines; RF sample s of line l at l*samples+s
//   <run>/frames/frame-NNN.json   the frame's record: stage (axis, commanded
//                                 position), tracker poses (T_tracker_body
//                                 4x4 row-major, t_s) of the probe and the
//                                 phantom target, scanner's nominal pixel
//                                 spacing and speed of sound, file names.
//                                 Written last: a frame is complete when its
//                                 json exists and the log has its sample.
//   <run>/manifest.json           every complete frame in order, with the
//                                 protocol parameters and the run status
//                                 (rewritten at the end of every process)
//   <run>/truth/                  GROUND TRUTH of the twin, for tests only,
//                                 never input of a calibration:
//                                 imaging.json (T_transducer_image, true and
//                                 nominal pixel spacing, the scene) and
//                                 frame-NNN.json (true stage position, true
//                                 poses, true face lines)
//
// Everything simulated is keyed to the protocol step (stage jitter, tracker
// noise, the twin's electronic noise), so a run killed at any moment and
// continued with ResumeWedgeRun ends with exactly the files of an
// uninterrupted one. A device failure (stage alarm, tracker that stops
// answering or loses a body) ends the run with status failed and a message
// naming the device; every frame acquired before it is kept and listed.
#pragma once

#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libcal/io/document_error.h"
#include "libcal/ultrasound/phantom.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/protocol.h"
#include "rigs/protocol/runner.h"
#include "rigs/tracking/tracker.h"
#include "rigs/ultrasound/bmode_twin.h"

namespace calbench::rigs {

struct WedgeParams {
  int positions = 10;    // frames, >= 1
  double step_mm = 2;    // stage increment between frames (sign = direction)
  double first = 0;      // first stage position (mm)
  double speed = 0;      // 0 = axis maximum
  double dwell_s = 0.2;  // settle before each frame
};
nlohmann::json ToJson(const WedgeParams& p);
// Throws std::invalid_argument naming the field.
WedgeParams WedgeParamsFromJson(const nlohmann::json& j);

// The wedge section of a bench file, beside its "devices":
//
//   "wedge": {
//     "stage": "probe_stage",         a linear_axis of "devices"
//     "carries": "probe" | "phantom", what the stage moves
//     "reference_position": 20,       stage position (mm) at which the probe
//                                     sits at the phantom's design placement
//     "axis_direction": [0, 1, 0],    the carriage's direction, phantom frame
//     "phantom": "multiwedge-5",      fixtures/phantoms id
//     "T_tracker_phantom": {"rotation_vector": [..], "translation": [..]},
//                                     the phantom at the reference position
//     "tracker": {"name": "optical_tracker", "backend": "sim",
//                 "noise_mm": 0.1, "noise_deg": 0.05, "seed": 7,
//                 "probe_body": "probe", "phantom_body": "phantom",
//                 "sim": {"hidden_bodies": [], "stop_answering_after": 0,
//                         "absent": false}},
//     "probe": {"backend": "sim", "depth_mm": 40, "scan_lines": 128,
//               "T_transducer_array": {"rotation_vector": [..], "translation": [..]}},
//     "scanner": {"width": 640, "height": 480, "assumed_speed_of_sound": 1540},
//     "medium": {"speed_of_sound": 1540, "seed": 3},
//     "acquisition": {"positions": 10, "step_mm": 2, "first": 41, "speed": 0, "dwell_s": 0.2}
//   }
//
// "acquisition" is the bench's default protocol (WedgeRig::acquisition);
// each field is optional (WedgeParams defaults), and without "first" the
// positions are centred on reference_position.
//
// Every device named must exist: a stage that is not a linear axis of the
// bench, a backend other than "sim" (no real tracker or scanner driver yet)
// or an absent tracker are errors naming the file and JSON path.
// Where things are: the stage translates the carried part by
// (x - reference_position) along axis_direction (phantom frame).
struct WedgeGeometry {
  bool stage_carries_probe = true;
  double reference_position = 0;
  Eigen::Vector3d axis_direction = Eigen::Vector3d::UnitY();  // unit, phantom frame
  RigidTransform T_tracker_phantom_reference;     // the phantom at the reference position
  RigidTransform T_phantom_transducer_reference;  // the phantom's design placement of the probe
};

struct WedgeRig {
  Bench bench;
  std::string stage;
  WedgeGeometry geometry;
  Phantom phantom;
  std::shared_ptr<SimTracker> tracker;
  std::string probe_body, phantom_body;
  std::shared_ptr<BModeTwin> twin;
  WedgeParams acquisition;  // the bench's default protocol parameters

  // The true scene at the stage's current true carriage position.
  RigidTransform TruePhantomTransducer() const;
  RigidTransform TrueTrackerPhantom() const;
  RigidTransform TrueTrackerTransducer() const;
  double TrueStagePosition() const;
};

// Loads a bench file with a "wedge" section; phantoms from
// <fixtures_root>/phantoms. Throws BenchError naming the file and path.
WedgeRig LoadWedgeRig(const std::filesystem::path& bench_file,
                      const std::filesystem::path& fixtures_root);
WedgeRig LoadWedgeRigJson(const nlohmann::json& j, const std::string& source,
                          const std::filesystem::path& fixtures_root);

// The B-mode twin of a bench section's "probe" (backend sim, depth_mm,
// scan_lines, T_transducer_array), "scanner" (width, height,
// assumed_speed_of_sound) and "medium" (speed_of_sound, seed,
// scatterer_density_per_mm3): the wedge's and the stage-steps' format.
// Throws DocumentError naming the JSON path.
std::shared_ptr<BModeTwin> ReadBModeTwinSection(const JsonNode& section);

// Name of the acquisition device the protocol's acquire steps address.
inline constexpr const char* kWedgeFrameDevice = "wedge_frame";

// home, then per position: move, settle, acquire (tags {index, nominal}),
// checkpoint. Throws std::invalid_argument if a position is outside the
// stage's soft limits (naming it and the limits).
Protocol MakeWedgeProtocol(const WedgeParams& params, const std::string& stage, const Axis& axis);

// Starts a run into run_dir (created; must not hold a run log) or continues
// one (resume). Writes truth/imaging.json, runs the protocol, then the
// manifest (also after a failure: the frames acquired are listed). info's
// bench_sha256 should be rig.bench.sha256: a resume on a changed bench file
// is refused. Throws ProtocolError before anything moves when the protocol
// cannot run (positions outside the soft limits: std::invalid_argument).
RunResult StartWedgeRun(WedgeRig& rig, const WedgeParams& params, const std::filesystem::path& run_dir,
                        const RunInfo& info, RunControl& control);
RunResult ResumeWedgeRun(WedgeRig& rig, const WedgeParams& params, const std::filesystem::path& run_dir,
                         const RunInfo& info, RunControl& control);

// The parameters a run folder's log was started with.
WedgeParams WedgeParamsFromRun(const std::filesystem::path& run_dir);

// Rebuilds <run>/manifest.json from the run log and the frame records;
// returns its content.
nlohmann::json WriteWedgeManifest(const std::filesystem::path& run_dir);

std::filesystem::path WedgeRunLog(const std::filesystem::path& run_dir);  // <run>/run.jsonl

// Row-major 4x4 JSON of a transform, as in frame records.
nlohmann::json TransformToJson(const RigidTransform& T);
// Inverse of TransformToJson; throws std::invalid_argument if not a rigid 4x4.
RigidTransform TransformFromJson(const nlohmann::json& j);

}  // namespace calbench::rigs
