// The needle paper's pivot test (issue 15, point 2; Najafi et al. 2015:
// "the tip of the needle was fixed at a pivot point, and the needle was
// rotated in a circular motion", tilt 14.8 deg RMS, pivot RMS 0.41 mm): the
// needle's tip sits in a divot while two rotary axes turn it about the tip
// (an azimuth table with a tilt cradle on it: rotations about two axes, so
// the tip's offset along the needle is determined), and the needle tracker
// measures every camera frame. Each frame's T_camera_needle (z along the
// needle, origin at the tracked tip: NeedlePoseFromTip) goes into a pivot
// chain log, evaluated by chain::EvaluateChainLog (pose and line methods).
//
// The bench file's "pivot" section, beside "needle_camera" (needle_bench.h):
//
//   "pivot": {
//     "azimuth_axis": "pivot_azimuth",   rotary_axis of "devices" (rad)
//     "tilt_axis": "pivot_tilt",         rotary_axis of "devices" (rad)
//     "T_camera_pivot": {"rotation_vector": [..], "translation": [..]},
//                                        the TRUE pivot frame: origin at the
//                                        divot, z the azimuth axis; the
//                                        needle (tip to hub) is
//                                        Rz(azimuth) Ry(tilt) z
//     "backdrop": {"distance_mm": 150, "albedo": 0.7},
//                                        the stand's light backboard behind
//                                        the needle, normal to the optical
//                                        axis (optional; these defaults)
//     "acquisition": {PivotParams fields, each optional}
//   }
//
// Protocol: home both axes, then per tilt a move of the tilt axis and per
// azimuth a checkpoint, a move, a settle and an acquire (tags {index,
// tilt, azimuth}). The needle's true pose comes from the axes' TRUE
// carriage positions (backlash, jitter) and the tip's play in the divot
// (tip_wobble_mm, keyed to the step). A frame whose needle the tracker does
// not find is skipped and named (progress, frames.json, the chain log's
// condition.skipped).
#pragma once

#include <nlohmann/json.hpp>

#include <vector>

#include "rigs/motion/axis.h"
#include "rigs/protocol/chain_run.h"
#include "rigs/protocol/protocol.h"

namespace calbench::rigs {

struct PivotParams {
  std::vector<double> tilts_deg = {8, 15};  // tilt axis positions; >= 2 for a determined tip offset
  int azimuths = 6;                         // frames per tilt, evenly over azimuth_span_deg
  double azimuth_span_deg = 300;
  double dwell_s = 0.2;
  double tip_wobble_mm = 0.03;  // the tip's play in the divot, 1 sigma per axis
  std::uint64_t wobble_seed = 7;
  bool sensor_noise = true;
};
nlohmann::json ToJson(const PivotParams& p);
// Throws std::invalid_argument naming the field.
PivotParams PivotParamsFromJson(const nlohmann::json& j);

inline constexpr const char* kPivotFrameDevice = "pivot_frame";

// Throws std::invalid_argument for a tilt or azimuth outside the axes'
// soft limits.
Protocol MakePivotProtocol(const PivotParams& params, const std::string& tilt_axis, const Axis& tilt,
                           const std::string& azimuth_axis, const Axis& azimuth);

// The live pivot protocol (chain_run.h), as RunGridProtocol.
ChainRunResult RunPivotProtocol(const ChainRunRequest& request);

}  // namespace calbench::rigs
