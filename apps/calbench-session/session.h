// The simulated bench session: every calibration and accuracy protocol run
// end to end against the simulated rigs, writing calibration documents and
// a report. Each stage is a function of the session context; the report
// collects what every stage measured against the twins' ground truth.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace calbench::session {

struct Context {
  std::filesystem::path fixtures_dir;
  std::filesystem::path out_dir;
  std::uint64_t seed = 1;
  std::string operator_name;
  std::string command_line;
};

// What a stage reports: a headline, lines for the human report, and the
// same numbers in machine-readable form.
struct StageResult {
  std::string name;
  bool ok = true;
  std::vector<std::string> lines;
  nlohmann::json numbers = nlohmann::json::object();
  std::vector<std::filesystem::path> files;
};

struct Stage {
  std::string name;
  std::string description;
  std::function<StageResult(const Context&)> run;
};

// The stages in bench order: camera intrinsics first (every later chain
// inherits its error), then the transducer calibrations, then accuracy.
std::vector<Stage> AllStages();

// Stage implementations (one file each).
StageResult RunCameraSessionStage(const Context& ctx);
StageResult RunMirrorStage(const Context& ctx);
StageResult RunAxisStage(const Context& ctx);

}  // namespace calbench::session
