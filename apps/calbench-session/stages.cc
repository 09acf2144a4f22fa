#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "apps/calbench-session/session.h"

namespace calbench::session {

bool Goal::ok() const {
  if (!std::isfinite(measured)) return false;
  switch (bound) {
    case Bound::kBelow: return measured < limit;
    case Bound::kAtLeast: return measured >= limit;
    case Bound::kAbove: return measured > limit;
  }
  return false;
}

std::string Goal::GoalText() const {
  const char* op = bound == Bound::kBelow ? "<" : bound == Bound::kAtLeast ? ">=" : ">";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s %g %s", op, limit, unit.c_str());
  return buf;
}

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

bool StageResult::ok() const {
  return failures.empty() && !goals.empty() &&
         std::all_of(goals.begin(), goals.end(), [](const Goal& g) { return g.ok(); });
}

std::vector<Stage> AllStages() {
  return {
      {"camera-intrinsics", "render a calibration set of the tracking camera and calibrate it",
       RunCameraSessionStage},
      {"camera-to-transducer", "mirror-based camera-to-transducer calibration (needle paper)",
       RunMirrorStage},
      {"image-to-transducer", "ultrasound image-to-transducer calibration with the multi-wedge phantom",
       RunWedgeStage},
      {"axis-tests", "ISO 230-2 positioning tests of the bench's linear stages", RunAxisStage},
      {"marker-shape", "marker shape calibration at the 15 locations, held out against the twin", RunMarkerStage},
      {"chain-stage-steps", "the needle paper's water-bath test (26 points) with the camera, mount and image documents",
       RunStageStepsStage},
      {"chain-grid", "the needle paper's 4 x 5 grid test with the camera and mount documents", RunGridStage},
      {"chain-pivot", "the needle paper's pivot test with the camera and mount documents", RunPivotStage},
      {"chain-robot-chain", "the marker paper's robot chain through the volume (Table I), with the marker-shape document",
       RunRobotChainStage},
  };
}

std::vector<Stage> SelectStages(const std::vector<Stage>& all, const std::vector<std::string>& only) {
  std::string names;
  for (const Stage& s : all) names += (names.empty() ? "" : ", ") + s.name;
  for (const std::string& name : only) {
    const bool known = std::any_of(all.begin(), all.end(), [&](const Stage& s) { return s.name == name; });
    if (!known) throw std::invalid_argument("unknown stage '" + name + "'; the stages are: " + names);
  }
  std::vector<Stage> out;
  for (const Stage& s : all) {
    if (only.empty() || std::find(only.begin(), only.end(), s.name) != only.end()) out.push_back(s);
  }
  return out;
}

}  // namespace calbench::session
