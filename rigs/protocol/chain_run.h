// A live closed-chain accuracy protocol (issue 15): what `eval-chain run`
// hands a protocol and what it gets back. Each protocol (stage-steps, grid,
// pivot: the needle paper's; robot-chain: the marker paper's) runs its steps
// on the protocol runner over a bench file, measures with the project's
// trackers (the needle tracker on camera images, the marker tracker on
// ultrasound volumes, B-mode point segmentation with the image-to-transducer
// calibration), and records:
//
//   <run_dir>/run.jsonl       the runner's run log (rigs/protocol/run_log.h)
//   <run_dir>/chain-log.csv   the samples as a chain log
//                             (libcal/chain/chain_log.h), written atomically
//                             after every sample: what `eval-chain evaluate`
//                             reads, so that a live run and its recorded log
//                             give identical figures
//
// The bench file holds one section per protocol ("stage_steps", "grid",
// "pivot", "robot_chain") beside its "devices"; the calibration documents
// the trackers load are given here (the session passes the ones its earlier
// stages wrote), never taken from the twin's truth.
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "libcal/chain/chain_log.h"
#include "libcal/chain/error_budget.h"
#include "rigs/protocol/runner.h"

namespace calbench::rigs {

struct ChainCalibrations {
  std::filesystem::path camera_intrinsics;     // a camera-model file (needle protocols)
  std::filesystem::path camera_to_transducer;  // cal-mirror's document (needle protocols)
  std::filesystem::path image_to_transducer;   // cal-wedge's document (stage-steps)
  std::filesystem::path marker_shape;          // cal-marker's document (robot-chain)
};

struct ChainRunRequest {
  std::filesystem::path bench_file;
  std::filesystem::path fixtures_root;
  std::filesystem::path run_dir;  // created; must not hold a run unless resume
  bool resume = false;            // continue the run recorded in run_dir
  ChainCalibrations calibrations;
  nlohmann::json parameters = nlohmann::json::object();  // overrides of the bench's protocol parameters
  std::string operator_name;
  // One line per sample and per phase ("sample 12/26: ..."), for the
  // caller to print (flushed) so long runs show progress.
  std::function<void(const std::string& line)> progress;
  RunControl* control = nullptr;  // pause / abort (optional)
};

struct ChainRunResult {
  RunResult run;          // completed / aborted / failed, with the reason
  chain::ChainLog log;    // every complete sample: exactly what chain-log.csv holds
  std::filesystem::path chain_log_file;
  // Predicted from the calibrations' covariances and the measurement noise
  // (measured_rms_mm filled from the run's samples).
  std::optional<chain::ErrorBudget> budget;
  // Twin only: the simulated truth (e.g. the true error of every sample,
  // the true transforms), for tests and the session's scoring; empty on
  // real hardware.
  nlohmann::json truth = nlohmann::json::object();
};

}  // namespace calbench::rigs
