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
// Errors name the file and JSON path (RFC 6901); an unknown member (a typo) too.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "libcal/io/document_error.h"
#include "rigs/camera/capture_camera.h"
#include "rigs/motion/reference.h"
#include "rigs/motion/sim_stage.h"
#include "rigs/protocol/device_set.h"
#include "rigs/protocol/runner.h"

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

// A bench file read once: its JSON through the bounded reader (hostile
// nesting, huge strings and numbers beyond a double are refused with the
// line, column and JSON Pointer), the name errors give it, and the SHA-256
// of its bytes (a run's start record holds it; a resume on a changed bench
// is refused). Throws BenchError naming the file (also for a directory).
struct BenchFile {
  nlohmann::json json;
  std::string source;
  std::string sha256;
};
BenchFile ReadBenchFile(const std::filesystem::path& file);

Bench LoadBench(const std::filesystem::path& file, const BenchOptions& options = {});
// The devices of a bench file already read (its sha256 included).
Bench LoadBench(const BenchFile& file, const BenchOptions& options = {});
// Same from parsed JSON; `source` names it in errors.
Bench LoadBenchJson(const nlohmann::json& j, const std::string& source,
                    const BenchOptions& options = {});

// A protocol's rig (any struct with a Bench `bench`) from its bench file:
// read_json(json, source) builds it from the parsed file (the protocol's
// LoadXRigJson), then the rig's bench carries the file's SHA-256.
template <typename ReadJson>
auto LoadBenchRig(const std::filesystem::path& file, ReadJson&& read_json) {
  const BenchFile f = ReadBenchFile(file);
  auto rig = read_json(f.json, f.source);
  rig.bench.sha256 = f.sha256;
  return rig;
}

// A protocol's section of a bench file ("marker", "wedge", ...) beside its
// "devices": read(section) reads it with JsonNode; the DocumentError that
// names the file and JSON path is thrown as the BenchError of every loader.
template <typename Read>
void ReadBenchSection(const nlohmann::json& j, const std::string& source, const char* section, Read&& read) {
  try {
    read(JsonNode(j, source).At(section));
  } catch (const DocumentError& e) {
    throw BenchError(e.what());
  }
}

// A fixture a bench section names by id: <fixtures_root>/<folder>/<id>.json,
// read by read(file) (and its path put in *file). One that cannot be read
// fails at the id's JSON path: "<what> fixture "<id>" not usable: <why>".
template <typename Read>
auto ReadBenchFixture(const JsonNode& id, const std::filesystem::path& fixtures_root, const char* folder,
                      const char* what, Read&& read, std::filesystem::path* file = nullptr) {
  const std::string name = id.NonEmptyString();
  const std::filesystem::path path = fixtures_root / folder / (name + ".json");
  if (file) *file = path;
  try {
    return read(path);
  } catch (const std::exception& e) {
    id.Fail(std::string(what) + " fixture \"" + name + "\" not usable: " + e.what());
  }
}

// ------------------------------------------------- a protocol's run folder

// <run_dir>/run.jsonl: the run log of every bench protocol's run folder.
std::filesystem::path RunLogIn(const std::filesystem::path& run_dir);

// Before anything is written into run_dir: a start refuses a folder with a
// run log, a resume one without, both a file (ProtocolError naming the
// folder and what to do: --resume, or a new folder).
void CheckRunFolder(const std::filesystem::path& run_dir, bool resume);

// StartRun (resume false) or ResumeRun of the run log in run_dir, with the
// protocol's acquire device among devices.references under its name for
// this call only (it refers to the caller's protocol; removed also when the
// run throws).
RunResult RunWithDevice(bool resume, const Protocol& protocol, DeviceSet& devices, const RunInfo& info,
                        const std::filesystem::path& run_dir, RunControl& control,
                        std::shared_ptr<PositionReference> device);

}  // namespace calbench::rigs
