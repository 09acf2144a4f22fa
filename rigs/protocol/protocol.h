// A protocol is data: a list of steps that can be listed, checked against
// the devices' soft limits and time-estimated before anything moves.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace calbench::rigs {

class DeviceSet;

enum class StepKind {
  home,        // home the axis `device`
  move,        // move `device` to `target` at `speed` (0 = axis max)
  settle,      // dwell `duration_s` (vibration decay before a measurement)
  acquire,     // record one sample of `device` (a PositionReference) for axis `axis`
  checkpoint,  // a safe place to pause
  prompt,      // ask the operator to confirm `text`
};
const char* ToString(StepKind k);

struct Step {
  StepKind kind = StepKind::checkpoint;
  std::string device;
  std::string axis;           // acquire: the axis whose position is sampled
  double target = 0;          // move
  double speed = 0;           // move
  double duration_s = 0;      // settle
  std::string text;           // prompt / checkpoint label
  nlohmann::json tags = nlohmann::json::object();  // acquire: copied into the sample record
};

struct Protocol {
  std::string name;
  nlohmann::json parameters = nlohmann::json::object();  // what generated it (for --resume)
  std::vector<Step> steps;
};

// One line per step, e.g. "  12 move phantom_stage -> 37.5 mm".
std::string ListProtocol(const Protocol& protocol);

// Every problem that would stop the run (unknown device, target outside soft
// limits, speed above the axis maximum, acquire of an axis without
// reference), each naming the step. Empty when the protocol can run.
std::vector<std::string> CheckProtocol(const Protocol& protocol, const DeviceSet& devices);

// Estimated duration in seconds: trapezoidal move times (TrapezoidProfile)
// plus settle times and dwells. Homing is estimated as a full-range seek.
// Prompts count as zero (operator time is unknown).
double EstimateDuration(const Protocol& protocol, const DeviceSet& devices);

}  // namespace calbench::rigs
