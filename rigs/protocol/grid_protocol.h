// The needle paper's grid test (issue 15, point 2; Najafi et al. 2015): a
// 3-D-printed plate with 4 x 5 holes at 10 mm (fixtures/devices/
// grid-4x5-10mm.json) is located by the checkerboard printed on it (its
// pose from one camera frame: the project's chessboard detection and PnP
// through the CALIBRATED intrinsics), then the needle's tip is put into
// every hole and the needle tracker measures the tip in each camera frame.
// The tip errors against the holes (chain::EvaluateGrid) are the test's
// figures (tip RMS 0.49 mm in the paper).
//
// The bench file's "grid" section, beside "needle_camera" (needle_bench.h):
//
//   "grid": {
//     "device": "grid-4x5-10mm",           fixtures/devices id
//     "T_camera_plate": {"rotation_vector": [..], "translation": [..]},
//                                          the plate's TRUE pose (twin)
//     "insertion_axis": "grid_insertion",  a linear_axis of "devices": the
//                                          needle guide's slide that lowers
//                                          the needle into a hole
//     "seat_position": 10, "lift_position": 2,   slide positions (mm)
//     "needle_angle_deg": 45,              the seated needle's angle to the
//     "needle_azimuth_deg": -80,           optical axis and its azimuth
//                                          about it (NeedleThrough's), tip
//                                          away from the camera
//     "corner_sigma_px": 0.05,             the detected corners' noise (1
//                                          sigma), for the error budget
//     "gross_error_mm": 5,                 a tracked tip farther than this
//                                          from its hole is a tracking
//                                          failure: skipped and named (the
//                                          stated outlier rule; ten times
//                                          the paper's 0.49 mm RMS)
//     "acquisition": {GridParams fields, each optional}
//   }
//
// Protocol: home the slide, lift, acquire the plate (frame without the
// needle: checkerboard -> T_camera_plate), then per hole a checkpoint, seat
// (the operator / positioner puts the tip into the hole; the twin places it
// off the hole by a Gaussian of placement_sigma_mm per in-plane axis, keyed
// to the step), settle, acquire (frame -> tracker -> tip), lift. A frame
// whose needle the tracker does not find is recorded as skipped, named in
// the progress, in frames.json and in the chain log's condition.skipped;
// the plate's checkerboard not found fails the run, naming the frame.
#pragma once

#include <nlohmann/json.hpp>

#include <utility>
#include <vector>

#include "libcal/chain/needle_protocols.h"
#include "rigs/protocol/chain_run.h"
#include "rigs/protocol/protocol.h"

namespace calbench::rigs {

struct GridParams {
  std::vector<std::pair<int, int>> holes;  // (row, col); empty: all, row by row
  double dwell_s = 0.2;                    // settle before each frame
  double placement_sigma_mm = 0.1;         // the tip's placement error, 1 sigma per in-plane axis
  std::uint64_t placement_seed = 5;
  bool sensor_noise = true;                // false: frames without read and shot noise
};
nlohmann::json ToJson(const GridParams& p);
// Throws std::invalid_argument naming the field.
GridParams GridParamsFromJson(const nlohmann::json& j);

// The plate as the fixture describes it.
struct GridDevice {
  std::string id;
  chain::GridLayout layout;
  double hole_diameter_mm = 1.2;
  int board_cols = 7, board_rows = 4;  // inner corners
  double square_mm = 4, margin_mm = 2;
  double outline[4] = {0, 0, 0, 0};  // x0 y0 x1 y1, plate frame
  double plate_albedo = 0.7, hole_albedo = 0.15;
  double hole_position_sigma_mm = 0;
};
// Throws BenchError naming the file and JSON path.
GridDevice LoadGridDevice(const std::filesystem::path& file);

inline constexpr const char* kGridFrameDevice = "grid_frame";

// The protocol on slide `axis`: home, lift, plate, then per hole
// checkpoint, seat, settle, acquire (tags {kind: "hole", row, col}), lift.
// Throws std::invalid_argument for a hole outside the layout.
Protocol MakeGridProtocol(const GridParams& params, const chain::GridLayout& layout, const std::string& axis,
                          double seat_position, double lift_position);

// The live grid protocol (chain_run.h): bench file with "needle_camera"
// and "grid"; the tracker from request.calibrations. Bench and calibration
// errors are thrown (BenchError, track_needle::CalibrationRefused,
// ProtocolError) before anything moves; device failures end the run with
// status failed (result.run), every sample before kept.
ChainRunResult RunGridProtocol(const ChainRunRequest& request);

}  // namespace calbench::rigs
