// The `robot-chain` accuracy protocol (issue 15, point 2): the marker
// paper's closed-chain evaluation (Stoll, Ren, Dupont 2012, section V-C,
// eqs. 39-41, Table I) run live on the protocol runner.
//
// A robot carries the instrument with the marker through a trajectory in
// the 3-D probe's volume, then (ISO 9283) repeats a few commanded poses.
// Per pose:
//   - the robot's encoders give T_robot_wrist (nominal kinematics);
//   - the volume twin renders the volume with the instrument where the
//     robot TRULY holds it (rigs/ultrasound/volume_twin.h; T_im_M =
//     T_im_base T_base_wrist T_wrist_M with the true wrist and mount);
//   - the marker tracker (libcal/marker/marker_tracker.h, with its pose
//     filter and the marker-shape calibration document of the request)
//     measures T_image_marker; its innovation filter's jump flag is logged.
// The samples form a chain log (libcal/chain/chain_log.h, protocol
// robot-chain, the mount's NOMINAL T_wrist_marker in the header) that
// chain::EvaluateChainLog evaluates exactly as a recorded one.
//
// The logged T_image_marker is the tracker's measurement of that volume
// (MarkerMeasurement::T_im_M), not the filtered pose: the robot stops at
// every pose, which a constant-velocity filter follows with a lag. The
// filter narrows the search and flags jumps. A repeated visit (ISO 9283)
// is reached by a move away and back, so the tracker starts a new track
// there (a jump by construction is not a tracking failure).
//
// A volume without a pose (too few ridges, no shaft, marker outside, ...)
// gives no chain-log sample: the run log's sample of that pose records
// measured = 0 and the chain log's test conditions name it
// ("excluded.pose-007: too_few_ridges: ..."). Sample numbers in the chain
// log are consecutive over the poses that gave one.
//
// Run folder: run.jsonl (the runner's log; one acquire step per pose,
// tags {pose, visit}, measured = 1 for a sample, 0 for an excluded pose) and
// chain-log.csv, written atomically after each pose (a sample of a
// resumed run rewritten from the file may differ from it in the last bit
// of a rotation vector, Log(Exp(r)) != r). Resume: the samples
// of chain-log.csv up to the run log's last recorded pose are kept, the
// rest redone. The volume's noise is keyed to the pose; the robot twin
// draws its repeatability per move, so a resumed pose lands within the
// repeatability of where it did. The tracker starts a new track at the
// first pose after a resume.
//
// Bench section (beside "devices"; lengths mm, angles rad unless _deg):
//
//   "robot_chain": {
//     "robot": "chain_robot",                    a robot of "devices" (sim)
//     "shape": "stoll2012-example2",             fixtures/markers id: the design
//     "twin": {"seed": 7, "manufacturing_peak_mm": 0.3},  the marker as built
//     "T_base_image": {"rotation_vector", "translation"},  truth (also plans the moves)
//     "T_wrist_marker": {...},                   the mount's truth
//     "T_wrist_marker_nominal": {...},           its drawing value (the log's header)
//     "volume_twin": {"probe": "x4-volume", "depth_mm", "elevation_opening_deg",
//                     "elevation_aperture_mm", "elevation_near_fwhm_mm", "roi_voxels": [x, y, z],
//                     "roi_centre_mm": [x, y, z], "instrument_seed", "scan_seed",
//                     "noise", "min_ridge_height_mm", "surface_radius_mm"},
//     "trajectory": {RobotChainParams fields, each optional},
//     "sim": {"stop_answering_after": 0}        twin fault: the robot stops
//                                               answering after N moves
//   }
#pragma once

#include <nlohmann/json.hpp>

#include <array>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "rigs/marker/marker_twin.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/chain_run.h"
#include "rigs/protocol/protocol.h"
#include "rigs/ultrasound/volume_twin.h"

namespace calbench::rigs {

// The commanded motion, as marker poses in the image frame. The trajectory
// is `poses` poses about a centre pose (marker origin centre_mm, shaft at
// pitch / yaw as eq. 37's phi, psi, roll about it), offset by Lissajous
// curves of the given amplitudes (translation in im, rotation vector in the
// centre's marker frame; the components run at 1, 2 and 3 cycles so that
// the wrist turns about every axis independently, which AX = ZB needs).
// Then `visit_cycles` rounds of the visit poses (offsets [dx, dy, dz mm,
// rx, ry, rz rad] from the centre), each reached from the centre pose
// (ISO 9283's cycle).
struct RobotChainParams {
  int poses = 24;
  double rate_hz = 5;  // poses per second of the trajectory: its time stamps
  std::array<double, 3> centre_mm{0, 0, 30};
  double pitch_rad = 0.35;
  double yaw_rad = 0;
  double roll_rad = 1.0;
  std::array<double, 3> translation_mm{3, 1.5, 3};
  std::array<double, 3> rotation_rad{0.12, 0.12, 0.5};
  std::vector<std::array<double, 6>> visits;
  int visit_cycles = 0;
};
nlohmann::json ToJson(const RobotChainParams& p);
// Throws std::invalid_argument naming the field.
RobotChainParams RobotChainParamsFromJson(const nlohmann::json& j);

// One commanded pose.
struct RobotChainPose {
  int pose = 0;
  int visit = -1;           // >= 0: a repeated visit of visit pose `visit`
  bool new_track = false;   // reached by a move away: the tracker starts a new track
  double time_s = 0;
  RigidTransform T_image_marker;  // where the marker should be (im)
};
std::vector<RobotChainPose> RobotChainPoses(const RobotChainParams& params);

struct RobotChainRig {
  Bench bench;
  std::string robot;
  std::string shape_id;
  std::filesystem::path shape_file;
  std::shared_ptr<const MarkerTwin> twin;  // its TrueShape() is the instrument's
  RigidTransform T_base_image;             // truth
  RigidTransform T_wrist_marker;           // truth
  RigidTransform T_wrist_marker_nominal;
  VolumeProbe probe;                       // the ROI box of the probe's grid
  std::optional<MarkedInstrument> instrument;  // set by the loader (it carries the true shape)
  VolumeScanSettings scan;
  double min_ridge_height_mm = 0.15;
  double surface_radius_mm = 1.7;
  // The robot's stated figures (its bench entry): the repeatability (the
  // twin: a uniform ball of this radius per move) and the encoder noise.
  double repeatability_mm = 0;
  double encoder_noise_rad = 0;
  RobotChainParams trajectory;  // the bench's default parameters
  // Twin fault: after this many moves the robot stops answering (0 = never).
  int stop_answering_after = 0;
};

// Loads a bench file with a "robot_chain" section (shapes and probes from
// <fixtures_root>). Throws BenchError naming the file and the JSON path.
RobotChainRig LoadRobotChainRig(const std::filesystem::path& bench_file, const std::filesystem::path& fixtures_root);
RobotChainRig LoadRobotChainRigJson(const nlohmann::json& j, const std::string& source,
                                    const std::filesystem::path& fixtures_root);

// The protocol's steps: home the pose axis, then per pose a checkpoint, a
// move of the pose axis (the robot to that pose) and an acquire. Throws
// ProtocolError before anything moves for fewer than chain::kMinChainSamples
// poses or a motion without rotation about two axes (naming the axis).
inline constexpr const char* kRobotChainPoseAxis = "robot_chain_pose";
inline constexpr const char* kRobotChainSampler = "robot_chain_volume";
Protocol MakeRobotChainProtocol(const RobotChainParams& params, const RobotChainRig& rig);

// The live protocol (rigs/protocol/chain_run.h). The request's bench file
// must have a "robot_chain" section; calibrations.marker_shape is the
// marker-shape document the tracker loads (empty: the nominal shape, said
// so in the chain log's conditions). parameters override the bench's
// trajectory. The result's log is what chain-log.csv holds; budget: the
// predicted chain position error beside the evaluation's RMS (the joint
// solve's, else the two-step's); truth: T_image_robot, T_wrist_marker and
// per sample the true tracker and robot errors. Throws BenchError,
// ProtocolError (before anything moves), DocumentError for an unreadable
// calibration.
ChainRunResult RunRobotChainProtocol(const ChainRunRequest& request);

}  // namespace calbench::rigs
