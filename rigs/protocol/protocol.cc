#include "rigs/protocol/protocol.h"

#include <cmath>
#include <sstream>

#include "rigs/motion/trapezoid.h"
#include "rigs/protocol/device_set.h"

namespace calbench::rigs {

const char* ToString(StepKind k) {
  switch (k) {
    case StepKind::home: return "home";
    case StepKind::move: return "move";
    case StepKind::settle: return "settle";
    case StepKind::acquire: return "acquire";
    case StepKind::checkpoint: return "checkpoint";
    case StepKind::prompt: return "prompt";
  }
  return "?";
}

std::string ListProtocol(const Protocol& p) {
  std::ostringstream o;
  o << "protocol " << p.name << " (" << p.steps.size() << " steps)\n";
  for (size_t k = 0; k < p.steps.size(); ++k) {
    const Step& s = p.steps[k];
    o << "  " << k << " " << ToString(s.kind);
    if (!s.device.empty()) o << " " << s.device;
    if (s.kind == StepKind::move) o << " -> " << s.target;
    if (s.kind == StepKind::settle) o << " " << s.duration_s << " s";
    if (s.kind == StepKind::acquire) o << " of " << s.axis << " " << s.tags.dump();
    if (!s.text.empty()) o << " \"" << s.text << "\"";
    o << "\n";
  }
  return o.str();
}

namespace {
std::string Where(size_t k, const Step& s) {
  return "step " + std::to_string(k) + " (" + ToString(s.kind) + " " + s.device + "): ";
}

void CheckMove(size_t k, const Step& s, const Axis& a, std::vector<std::string>& problems) {
  const AxisLimits& l = a.limits();
  const double tol = 0.5 * a.resolution();
  if (!(s.target >= l.soft_min - tol && s.target <= l.soft_max + tol)) {
    std::ostringstream m;
    m << Where(k, s) << "target " << s.target << " outside soft limits [" << l.soft_min << ", "
      << l.soft_max << "]";
    problems.push_back(m.str());
  }
  if (s.speed < 0 || s.speed > l.max_speed)
    problems.push_back(Where(k, s) + "speed " + std::to_string(s.speed) + " above axis maximum");
}
}  // namespace

std::vector<std::string> CheckProtocol(const Protocol& p, const DeviceSet& devices) {
  std::vector<std::string> problems;
  for (size_t k = 0; k < p.steps.size(); ++k) {
    const Step& s = p.steps[k];
    const bool axis_step = s.kind == StepKind::home || s.kind == StepKind::move;
    if (axis_step && !devices.axes.count(s.device)) {
      problems.push_back(Where(k, s) + "no such axis on this bench");
      continue;
    }
    if (s.kind == StepKind::move) CheckMove(k, s, *devices.axes.at(s.device), problems);
    if (s.kind == StepKind::acquire) {
      if (!devices.references.count(s.device))
        problems.push_back(Where(k, s) + "no such reference measurement on this bench");
      if (!devices.axes.count(s.axis)) problems.push_back(Where(k, s) + "no such axis " + s.axis);
    }
  }
  return problems;
}

double EstimateDuration(const Protocol& p, const DeviceSet& devices) {
  std::map<std::string, double> position;  // per axis, after homing
  double total = 0;
  for (const Step& s : p.steps) {
    if (s.kind == StepKind::settle) total += s.duration_s;
    if (s.kind != StepKind::home && s.kind != StepKind::move) continue;
    const Axis& a = devices.axis(s.device);
    const AxisLimits& l = a.limits();
    if (s.kind == StepKind::home) {
      total += (l.soft_max - l.soft_min) / l.max_speed;
      position[s.device] = 0;
      continue;
    }
    const double speed = s.speed > 0 ? s.speed : l.max_speed;
    const double d = std::abs(s.target - position[s.device]);
    total += TrapezoidProfile(d, speed, l.max_accel).duration() + a.settle_time_s();
    position[s.device] = s.target;
  }
  return total;
}

}  // namespace calbench::rigs
