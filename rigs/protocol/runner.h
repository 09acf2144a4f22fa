// Executes a Protocol against a DeviceSet, writing the run log, with
// pause/resume/abort control and crash recovery (--resume).
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "rigs/protocol/device_set.h"
#include "rigs/protocol/protocol.h"
#include "rigs/protocol/run_log.h"

namespace calbench::rigs {

// What the start record says about this run.
struct RunInfo {
  std::string tool_version;
  std::string operator_name;
  std::filesystem::path bench_file;
  std::string bench_sha256;
};

// Run control shared between the runner and the application. The app's
// SIGINT handler only sets pause_requested (async-signal-safe); the runner
// notices it at the next checkpoint. No global state in the library.
struct RunControl {
  std::atomic<bool> pause_requested{false};
  std::atomic<bool> abort_requested{false};
  // Called at a checkpoint while paused: true resumes, false aborts.
  // Unset: abort.
  std::function<bool()> on_pause;
  // Called at a prompt step: true = operator confirmed, false aborts. Unset: abort.
  std::function<bool(const std::string& text)> on_prompt;
  // Test hook, called before each step executes (e.g. to crash at step k).
  std::function<void(size_t step)> before_step;
};

enum class RunStatus { completed, aborted, failed };
const char* ToString(RunStatus s);

struct RunResult {
  RunStatus status = RunStatus::completed;
  std::string message;     // why it aborted / failed
  size_t next_step = 0;    // first step not done (protocol size when completed)
};

class ProtocolError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Checks the protocol (throws ProtocolError listing every problem, before
// any device is touched), creates the run log (must not exist), writes the
// start record, brings the devices up and runs every step. Device failures
// end the run with status failed (devices stopped and disabled), recorded in
// the log's stop record.
RunResult StartRun(const Protocol& protocol, DeviceSet& devices, const RunInfo& info,
                   const std::filesystem::path& runlog, RunControl& control);

// Continues the run recorded in `runlog`: locks it (RunLogError if another
// writer holds it), drops a torn last line, refuses if the bench file
// (SHA-256) or protocol differ, re-homes and re-approaches each axis's last
// position from the same side (replaying its last two moves as the same
// steps, so the simulated noise is the same), then runs the steps after the
// last recorded sample/prompt. Steps already recorded are never repeated. A
// run that already completed is left untouched and returns completed.
RunResult ResumeRun(const Protocol& protocol, DeviceSet& devices, const RunInfo& info,
                    const std::filesystem::path& runlog, RunControl& control);

// Whether the log holds a stop record with status completed.
bool RunCompleted(const RunLogContents& log);

// The start record of a run log (throws RunLogError if there is none).
nlohmann::json ReadStartRecord(const std::filesystem::path& runlog);
// The parameters of the protocol a run log was started with. Throws
// RunLogError naming the log's first line when the log is of another
// protocol than `name` (described to the user as `what`, e.g. "a wedge
// acquisition").
nlohmann::json ReadProtocolParameters(const std::filesystem::path& runlog, std::string_view name,
                                      std::string_view what);
// The same, turned into the protocol's parameters by parse; a
// std::invalid_argument from parse becomes a RunLogError naming that line.
template <typename Parse>
auto ParseProtocolParameters(const std::filesystem::path& runlog, std::string_view name, std::string_view what,
                             Parse parse) {
  const nlohmann::json parameters = ReadProtocolParameters(runlog, name, what);
  try {
    return parse(parameters);
  } catch (const std::invalid_argument& e) {
    throw RunLogError(RunLogPlace(runlog, 1) + ": " + e.what());
  }
}
// All sample records of a run log, in step order.
std::vector<nlohmann::json> ReadSamples(const std::filesystem::path& runlog);

}  // namespace calbench::rigs
