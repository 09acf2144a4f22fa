// The recorded log of a closed-chain accuracy test: what a live run writes
// and what a run on real hardware exports, read for evaluate (evaluation.h).
// One sample per line (CSV) or per array element (JSON), with the units and
// the frame names stated once.
//
// CSV:
//
//   # calbench chain log
//   # protocol: robot-chain              (robot-chain, pivot, stage-steps, grid)
//   # units: length=mm angle=rad         (length: nm um mm cm m in; angle: rad deg)
//   # frames: robot=ur5_base wrist=ur5_flange image=us_volume marker=marker
//   # T_wrist_marker: 3 -2 150 0.05 -0.03 0.4
//   # condition.medium: water bath, 21 C  (any condition.<name>: the test conditions)
//   sample,time_s,robot_tx,robot_ty,robot_tz,robot_rx,robot_ry,robot_rz,tracker_tx,...,jump,visit
//   0,0.0,...
//
// A pose is "tx ty tz rx ry rz": translation then rotation vector (axis x
// angle), T_a_b mapping frame-b points into frame a. Columns by protocol
// (sample and time_s always; sample numbers consecutive):
//   robot-chain  robot_*  T_robot_wrist (encoders), tracker_* T_image_marker,
//                jump (0/1, optional: the innovation filter's flag),
//                visit (optional: the commanded pose repeated, for ISO 9283;
//                -1 or empty: trajectory). Header: T_wrist_marker, the
//                mount's nominal value (the paper's method needs it).
//   pivot        tracker_*  T_tracker_needle (the needle's axis along z).
//   stage-steps  stage (mm), needle_px..pz a point and needle_dx..dz the
//                direction of the estimated needle axis (image frame),
//                us_x us_y the needle point segmented in the B-mode image
//                (image plane z = 0).
//   grid         hole_row, hole_col, tip_x tip_y tip_z (camera frame).
//                Header: T_camera_plate (the marker plane's pose),
//                grid_rows, grid_cols, grid_pitch, grid_origin "x y z"
//                (hole (0, 0) in the plate frame); defaults 4, 5, 10, 0 0 0.
// Frame roles: robot-chain robot wrist image marker; pivot tracker needle;
// stage-steps image; grid camera plate. A role not named keeps its role name.
//
// JSON: the same names,
//   {"format": "calbench-chain-log", "version": 1, "protocol": "robot-chain",
//    "units": {"length": "mm", "angle": "rad"}, "frames": {"robot": "..."},
//    "conditions": {"medium": "..."}, "T_wrist_marker": [6 numbers],
//    "samples": [{"sample": 0, "time_s": 0, "robot_tx": ..., ...}, ...]}
//   (grid: "T_camera_plate": [6], "grid": {"rows", "cols", "pitch", "origin": [3]}).
//
// Every error names the file and the line (CSV) or JSON Pointer, and what to
// do: a gap in the sample numbers, a missing or empty value, an unknown unit
// or protocol, time going backwards.
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "libcal/chain/needle_protocols.h"
#include "libcal/chain/robot_chain.h"

namespace calbench::chain {

class ChainLogError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class ChainProtocol { kRobotChain, kPivot, kStageSteps, kGrid };
std::string_view ToString(ChainProtocol p);
std::optional<ChainProtocol> ParseChainProtocol(std::string_view text);
// The frame roles of a protocol, in the order they are listed.
std::vector<std::string> FrameRoles(ChainProtocol p);

struct PivotSample {
  int index = 0;
  double time_s = 0;
  RigidTransform T_tracker_needle;
};

// A log in memory, millimetres and radians. A live run fills one and hands
// it to the same evaluation as a log read from a file.
struct ChainLog {
  std::string source;  // the file, as named in messages ("<live run>" for a run)
  ChainProtocol protocol = ChainProtocol::kRobotChain;
  std::map<std::string, std::string> frames;  // role -> the log's frame name
  nlohmann::json conditions = nlohmann::json::object();  // test conditions, as given
  std::vector<double> time_s;  // per sample, in order
  // robot-chain
  std::vector<RobotChainSample> robot;
  std::optional<RigidTransform> T_wrist_marker_nominal;
  // pivot
  std::vector<PivotSample> pivot;
  // stage-steps
  std::vector<StageStepSample> stage;
  // grid
  std::vector<GridSample> grid;
  RigidTransform T_camera_plate;
  GridLayout layout;

  std::string frame(const std::string& role) const {
    const auto it = frames.find(role);
    return it == frames.end() ? role : it->second;
  }
  size_t size() const { return time_s.size(); }
};

ChainLog ParseChainLogCsv(std::string_view text, const std::string& source);
ChainLog ParseChainLogJson(const nlohmann::json& json, const std::string& source);
// JSON when the first non-blank character is '{', else CSV.
ChainLog ReadChainLog(const std::filesystem::path& file);

// The log as CSV and as JSON (mm, rad), readable by the functions above:
// what a live run records.
std::string ChainLogCsv(const ChainLog& log);
nlohmann::json ChainLogJson(const ChainLog& log);

}  // namespace calbench::chain
