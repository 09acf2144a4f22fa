#include "rigs/protocol/runner.h"

#include <chrono>
#include <set>

#include "libcal/io/document_error.h"
#include "libcal/io/utc_time.h"

namespace calbench::rigs {

const char* ToString(RunStatus s) {
  switch (s) {
    case RunStatus::completed: return "completed";
    case RunStatus::aborted: return "aborted";
    case RunStatus::failed: return "failed";
  }
  return "?";
}

namespace {

using nlohmann::json;

std::string NowUtc() { return FormatUtcIso8601(std::chrono::system_clock::now()); }

// Devices a protocol touches, in name order.
std::set<std::string> UsedDevices(const Protocol& p) {
  std::set<std::string> d;
  for (const Step& s : p.steps) {
    if (!s.device.empty()) d.insert(s.device);
    if (!s.axis.empty()) d.insert(s.axis);
  }
  return d;
}

json ProtocolRecord(const Protocol& p) {
  return {{"name", p.name}, {"parameters", p.parameters}, {"steps", p.steps.size()}};
}

json StartRecord(const Protocol& p, const DeviceSet& devices, const RunInfo& info) {
  json cal = json::object();
  for (const std::string& d : UsedDevices(p))
    cal[d] = devices.calibration_ids.count(d) ? devices.calibration_ids.at(d) : "";
  return {{"type", "start"},          {"time_utc", NowUtc()},
          {"tool_version", info.tool_version}, {"operator", info.operator_name},
          {"bench_file", info.bench_file.string()}, {"bench_sha256", info.bench_sha256},
          {"devices", UsedDevices(p)}, {"calibrations", cal},
          {"protocol", ProtocolRecord(p)}};
}

// Move step k; the step index keys the simulated stage's noise, so the
// move replayed by a resume comes to rest exactly as it did the first time.
void Move(DeviceSet& devices, const Step& s, size_t k) {
  devices.axis(s.device).move_absolute(s.target, {.speed = s.speed, .key = k});
}

// Executes steps and owns the shutdown path; one per process run.
class Execution {
 public:
  Execution(const Protocol& p, DeviceSet& d, RunLogWriter& log, RunControl& c)
      : p_(p), devices_(d), log_(log), control_(c) {}

  RunResult run(size_t first, const std::function<void()>& prepare) {
    size_t k = first;
    try {
      bring_up();
      if (prepare) prepare();
      for (; k < p_.steps.size(); ++k) {
        if (control_.before_step) control_.before_step(k);
        if (control_.abort_requested) return finish(RunStatus::aborted, "abort requested", k);
        if (!execute(k)) return finish(RunStatus::aborted, aborted_reason_, k);
      }
    } catch (const std::exception& e) {
      return finish(RunStatus::failed, e.what(), k);
    }
    return finish(RunStatus::completed, "", k);
  }

 private:
  void bring_up() {
    for (const std::string& name : UsedDevices(p_)) {
      Device& d = devices_.device(name);
      if (d.lifecycle() == Lifecycle::unconfigured) d.configure();
      if (d.lifecycle() == Lifecycle::inactive) d.activate();
    }
  }

  // Stop every axis first (motion ends as fast as possible), then disable.
  void shut_down() noexcept {
    for (const std::string& name : UsedDevices(p_)) {
      if (devices_.axes.count(name)) devices_.axes.at(name)->stop();
    }
    for (const std::string& name : UsedDevices(p_)) {
      try {
        Device& d = devices_.device(name);
        if (d.lifecycle() == Lifecycle::active) d.deactivate();
      } catch (...) {
      }
    }
  }

  RunResult finish(RunStatus status, const std::string& message, size_t next) {
    shut_down();
    log_.append({{"type", "stop"}, {"time_utc", NowUtc()}, {"status", ToString(status)},
                 {"message", message}, {"next_step", next}});
    return {status, message, next};
  }

  // Returns false to abort.
  bool execute(size_t k) {
    const Step& s = p_.steps[k];
    switch (s.kind) {
      case StepKind::home: devices_.axis(s.device).home(); return true;
      case StepKind::move: Move(devices_, s, k); return true;
      case StepKind::settle: devices_.clock->sleep_for(SecondsToNanos(s.duration_s)); return true;
      case StepKind::acquire: acquire(k, s); return true;
      case StepKind::checkpoint: return checkpoint();
      case StepKind::prompt: return prompt(k, s);
    }
    return true;
  }

  void acquire(size_t k, const Step& s) {
    const double measured = devices_.reference(s.device).measure(k);
    log_.append({{"type", "sample"}, {"step", k}, {"t_s", devices_.clock->now_s()},
                 {"time_utc", NowUtc()}, {"device", s.device}, {"axis", s.axis},
                 {"commanded", devices_.axis(s.axis).position()}, {"measured", measured},
                 {"tags", s.tags}});
  }

  bool checkpoint() {
    if (!control_.pause_requested.exchange(false)) return true;
    if (control_.on_pause && control_.on_pause()) return true;
    aborted_reason_ = "aborted by operator while paused";
    return false;
  }

  bool prompt(size_t k, const Step& s) {
    if (!control_.on_prompt || !control_.on_prompt(s.text)) {
      aborted_reason_ = "operator declined: " + s.text;
      return false;
    }
    log_.append({{"type", "prompt"}, {"step", k}, {"time_utc", NowUtc()}, {"text", s.text}});
    return true;
  }

  const Protocol& p_;
  DeviceSet& devices_;
  RunLogWriter& log_;
  RunControl& control_;
  std::string aborted_reason_;
};

void RequireRunnable(const Protocol& p, const DeviceSet& devices) {
  const auto problems = CheckProtocol(p, devices);
  if (problems.empty()) return;
  std::string m = "protocol " + p.name + " cannot run:";
  for (const std::string& s : problems) m += "\n  " + s;
  throw ProtocolError(m);
}

// First step not yet recorded: after the last sample or prompt record.
size_t NextStep(const RunLogContents& log) {
  size_t next = 0;
  for (const json& r : log.records) {
    if (r.at("type") == "sample" || r.at("type") == "prompt")
      next = std::max(next, r.at("step").get<size_t>() + 1);
  }
  return next;
}

// Throws unless the log is a run of protocol p on this bench.
void CheckResumable(const RunLogContents& log, const Protocol& p, const RunInfo& info,
                    const std::filesystem::path& path) {
  const auto fail = [&](const std::string& m) {
    throw ProtocolError("cannot resume " + path.string() + ": " + m);
  };
  if (log.records.empty() || log.records.front().at("type") != "start") fail("no start record");
  const json& start = log.records.front();
  if (start.at("bench_sha256") != info.bench_sha256)
    fail("bench file changed since the run started (SHA-256 " +
         start.at("bench_sha256").get<std::string>() + " vs " + info.bench_sha256 + ")");
  if (start.at("protocol") != ProtocolRecord(p)) fail("protocol differs from the one started");
}

// Re-establishes, for each axis, the position and approach direction it had
// before step `next`: home, then replay its last two moves (the second to
// last sets the side the last one approaches from, which matters with
// backlash). No samples are taken. Each move is replayed as the step it was
// (same noise key), so the last one comes to rest exactly where it did.
void Reposition(const Protocol& p, size_t next, DeviceSet& devices) {
  std::map<std::string, std::vector<size_t>> moves;
  std::set<std::string> homed;
  for (size_t k = 0; k < next && k < p.steps.size(); ++k) {
    const Step& s = p.steps[k];
    if (s.kind == StepKind::home) homed.insert(s.device);
    if (s.kind == StepKind::move) moves[s.device].push_back(k);
  }
  for (const std::string& axis : homed) devices.axis(axis).home();
  for (const auto& [axis, list] : moves) {
    const size_t n = list.size();
    for (size_t i = n >= 2 ? n - 2 : 0; i < n; ++i) Move(devices, p.steps[list[i]], list[i]);
  }
}

}  // namespace

RunResult StartRun(const Protocol& p, DeviceSet& devices, const RunInfo& info,
                   const std::filesystem::path& runlog, RunControl& control) {
  RequireRunnable(p, devices);
  RunLogWriter log(runlog, /*create=*/true);
  log.append(StartRecord(p, devices, info));
  return Execution(p, devices, log, control).run(0, nullptr);
}

RunResult ResumeRun(const Protocol& p, DeviceSet& devices, const RunInfo& info,
                    const std::filesystem::path& runlog, RunControl& control) {
  RequireRunnable(p, devices);
  RunLogWriter log(runlog, /*create=*/false);  // the lock first: then read and repair
  const RunLogContents contents = RepairRunLog(runlog);
  CheckResumable(contents, p, info, runlog);
  if (RunCompleted(contents)) return {RunStatus::completed, "run already completed", p.steps.size()};
  const size_t next = NextStep(contents);
  log.append({{"type", "resume"}, {"time_utc", NowUtc()}, {"from_step", next},
              {"dropped_torn_line", contents.torn_tail}});
  return Execution(p, devices, log, control).run(next, [&] { Reposition(p, next, devices); });
}

bool RunCompleted(const RunLogContents& log) {
  for (const json& r : log.records)
    if (r.at("type") == "stop" && r.at("status") == "completed") return true;
  return false;
}

nlohmann::json ReadStartRecord(const std::filesystem::path& runlog) {
  const RunLogContents c = ReadRunLog(runlog);
  if (c.records.empty() || c.records.front().at("type") != "start")
    throw RunLogError("run log " + runlog.string() + ": no start record" +
                      (c.records.empty() ? " (the file is empty)" : " on line 1"));
  return c.records.front();
}

nlohmann::json ReadProtocolParameters(const std::filesystem::path& runlog, std::string_view name,
                                      std::string_view what) {
  const json start = ReadStartRecord(runlog);
  const json& protocol = start.at("protocol");
  if (protocol.at("name") != name)
    throw RunLogError(RunLogPlace(runlog, 1) + ": protocol " + DescribeValue(protocol.at("name")) + " is not " +
                      std::string(what) + " (" + std::string(name) + ")");
  return protocol.at("parameters");
}

std::vector<nlohmann::json> ReadSamples(const std::filesystem::path& runlog) {
  std::vector<json> samples;
  for (json& r : ReadRunLog(runlog).records)
    if (r.at("type") == "sample") samples.push_back(std::move(r));
  return samples;
}

}  // namespace calbench::rigs
