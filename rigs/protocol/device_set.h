// The devices a protocol runs against, looked up by name. Filled by the
// bench loader (or directly by tests).
#pragma once

#include <map>
#include <memory>
#include <string>

#include "rigs/motion/axis.h"
#include "rigs/motion/clock.h"
#include "rigs/motion/digital_io.h"
#include "rigs/motion/reference.h"
#include "rigs/motion/robot.h"

namespace calbench::rigs {

class DeviceSet {
 public:
  std::shared_ptr<Clock> clock;
  std::map<std::string, std::shared_ptr<Axis>> axes;
  std::map<std::string, std::shared_ptr<Robot>> robots;
  std::map<std::string, std::shared_ptr<PositionReference>> references;
  std::map<std::string, std::shared_ptr<DigitalLine>> lines;
  // Calibration id of each device (from the bench file), for run logs.
  std::map<std::string, std::string> calibration_ids;

  // Throw DeviceError naming the device when it is not in the set.
  Axis& axis(const std::string& name) const;
  PositionReference& reference(const std::string& name) const;
  Device& device(const std::string& name) const;
  bool has(const std::string& name) const;
  // All devices, for lifecycle transitions.
  std::map<std::string, Device*> all() const;
};

}  // namespace calbench::rigs
