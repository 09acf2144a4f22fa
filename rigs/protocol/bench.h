// Bench files (fixtures/benches/*.json): every device of a bench, its
// back-end (sim, or gpiod with chip and line offsets), calibration constants
// and, for twins, injected faults. Units follow the device type: linear axes
// in mm, rotary axes in rad, times in s (pulse timing in ns).
//
//   {"bench": "sim-default", "clock": "sim",
//    "devices": {
//      "<name>": {"type": "linear_axis" | "rotary_axis", "backend": "sim" | "gpiod",
//                 "calibration_id": "...", "steps_per_unit": 400,
//                 "soft_limits": [min, max], "max_speed": 40, "max_accel": 400,
//                 "settle_time_s": 0.1,  (times, noise sigmas, backlash: >= 0)
//                 "homing": {"direction": -1, "seek_speed": 10, "approach_speed": 0.5,
//                            "backoff": 2, "retract": 1, "home_position": 0},
//                 "backlash_compensation": {"enabled": true, "final_direction": 1,
//                                           "takeup": 0.5},
//                 "sim": {SimStageConfig fields: "backlash", "speed_limit", ...},
//                 "gpiod": {"chip": "gpiochip0", "lines": {"step": 17, "dir": 27,
//                           "enable": 22, "limit_min": 5, "limit_max": 6, "home": 13,
//                           "estop": 19}, "active_low": ["enable", "estop"],
//                           "pulse": {"step_high_ns": 3800, "step_low_ns": 3800,
//                                     "dir_setup_ns": 1300}}},
//      "<name>": {"type": "interferometer", "backend": "sim", "measures": "<axis>",
//                 "noise": 0.0005, "seed": 1},
//      "<name>": {"type": "robot", "backend": "sim", "dh": [[a, alpha, d, theta0] x6],
//                 "encoder_noise": 1e-5, "joint_offset_error": [6 x rad],
//                 "repeatability": 0.05, "max_joint_speed": 1, "seed": 1},
//      "<name>": {"type": "digital_input" | "digital_output", "backend": "sim"},
//      "<name>": {"type": "camera", "backend": "sim" | "v4l2" | "image_sequence",
//                 "device": "/dev/video0", "width": 1280, "height": 960,
//                 "nominal_focal_px": 1000}}}
//
// Every error names the file and the JSON path (RFC 6901 pointer).
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "rigs/camera/capture_camera.h"
#include "rigs/motion/sim_stage.h"
#include "rigs/protocol/device_set.h"

namespace calbench::rigs {

class BenchError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A camera of the bench. backend "sim" is the ray-traced twin (the tool
// that uses it chooses the twin's lens); otherwise capture opens a
// CaptureCamera. Cameras are not opened by the loader (a bench of stages
// must not hold the camera): CaptureCamera's constructor fails, naming the
// device, when the tool that needs it opens an absent one.
struct BenchCamera {
  bool simulated = false;
  CaptureCameraConfig capture;
  double nominal_focal_px = 0;  // rough focal length, for pose instructions
};

struct Bench {
  std::string name;
  std::string source;   // file path (or description) used in messages
  std::string sha256;   // of the file's bytes ("" for in-memory benches)
  DeviceSet devices;
  // Ground truth of simulated stages, by axis name (tests, twins).
  std::map<std::string, std::shared_ptr<SimCarriage>> carriages;
  // Reference measurement name -> the axis it measures.
  std::map<std::string, std::string> measures;
  std::map<std::string, BenchCamera> cameras;

  // The reference measuring `axis`; throws BenchError naming both when none.
  std::string reference_for(const std::string& axis) const;
};

struct BenchOptions {
  // configure() every device while loading, so an absent device (missing
  // gpiochip, ...) fails here, naming it, before anything can move.
  bool configure = true;
};

// A --bench argument of any tool: a path if it has a '/' or ends in
// ".json", else a bench id, <fixtures_root>/benches/<id>.json. Throws
// BenchError naming what was looked for (and the ids there are).
std::filesystem::path ResolveBenchFile(const std::string& arg,
                                       const std::filesystem::path& fixtures_root);

Bench LoadBench(const std::filesystem::path& file, const BenchOptions& options = {});
// Same from parsed JSON; `source` names it in errors.
Bench LoadBenchJson(const nlohmann::json& j, const std::string& source,
                    const BenchOptions& options = {});

}  // namespace calbench::rigs
