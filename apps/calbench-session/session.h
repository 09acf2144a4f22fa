// The simulated bench session: every calibration and accuracy protocol run
// end to end against the simulated rigs, writing calibration documents and
// a report. Each stage is a function of the session context; the report
// collects what every stage measured against the twins' ground truth.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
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

// A figure a stage measured and the goal it must meet. Both the stage's
// verdict (StageResult::ok) and the report are computed from the list of
// goals, so they cannot disagree.
struct Goal {
  enum class Bound { kBelow, kAtLeast, kAbove };  // measured < limit, >= limit, > limit
  std::string figure;  // what was measured, e.g. "T_camera_transducer translation error"
  std::string unit;    // "mm", "deg", "px", "%", "um"
  double measured = 0;
  Bound bound = Bound::kBelow;
  double limit = 0;

  // False for a measurement that is not finite.
  bool ok() const;
  // The goal as text: "< 0.4 mm", ">= 99 %".
  std::string GoalText() const;
};

// What a stage reports: its goals, lines for the human report, and numbers
// in machine-readable form. A stage that could not measure (a tool failed,
// an exception) records why in failures.
struct StageResult {
  std::string name;
  std::vector<Goal> goals;
  std::vector<std::string> failures;
  std::vector<std::string> warnings;  // shown, but not part of the verdict
  std::vector<std::string> lines;
  nlohmann::json numbers = nlohmann::json::object();
  // Which random seeds the session seed drove in this stage, and to what.
  nlohmann::json seeds = nlohmann::json::object();
  std::vector<std::filesystem::path> files;

  // ok: it measured (no failures), has goals, and meets every one.
  bool ok() const;
};

struct Stage {
  std::string name;
  std::string description;
  std::function<StageResult(const Context&)> run;
};

// The stages in bench order: camera intrinsics first (every later chain
// inherits its error), then the transducer calibrations, then accuracy.
std::vector<Stage> AllStages();

// The stages named in `only` (all when empty), in bench order. Throws
// std::invalid_argument for an unknown name, listing the stages there are.
std::vector<Stage> SelectStages(const std::vector<Stage>& all, const std::vector<std::string>& only);

// Stage implementations (one file each).
StageResult RunCameraSessionStage(const Context& ctx);
StageResult RunMirrorStage(const Context& ctx);
StageResult RunWedgeStage(const Context& ctx);
StageResult RunAxisStage(const Context& ctx);
StageResult RunMarkerStage(const Context& ctx);
// The closed-chain accuracy protocols (stage_chain.cc), each through
// eval-chain run with this session's calibration documents.
StageResult RunStageStepsStage(const Context& ctx);
StageResult RunGridStage(const Context& ctx);
StageResult RunPivotStage(const Context& ctx);
StageResult RunRobotChainStage(const Context& ctx);

// The camera model the mirror stage calibrates with: stage 1's
// camera-intrinsics.json in this session's folder (which is new for every
// session, so the file exists only if stage 1 ran and succeeded), or
// nullopt, and then the stage uses the bench's true camera and says so.
std::optional<std::filesystem::path> ChainedCamera(const Context& ctx);

// v with `digits` decimals, for a stage's summary lines.
std::string Fixed(double v, int digits);

}  // namespace calbench::session
