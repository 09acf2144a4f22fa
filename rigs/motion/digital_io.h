// Single digital lines: camera/ultrasound triggers, foot switches, door
// interlocks.
#pragma once

#include <memory>

#include "rigs/motion/clock.h"
#include "rigs/motion/device.h"

namespace calbench::rigs {

class DigitalLine : public Device {
 public:
  enum class Direction { input, output };
  DigitalLine(std::string name, Direction direction) : Device(std::move(name)), direction_(direction) {}
  Direction direction() const { return direction_; }
  // Logical level (active = true). read() works on both directions.
  virtual bool read() = 0;
  // Throws DeviceError on an input line or when inactive.
  virtual void write(bool active) = 0;
  // A trigger pulse: active for `width`, then inactive.
  void pulse(Clock& clock, Nanos width);

 protected:
  void require_output();

 private:
  Direction direction_;
};

// In-memory line. Tests (or other twins) drive an input with set_input().
class SimDigitalLine final : public DigitalLine {
 public:
  using DigitalLine::DigitalLine;
  bool read() override;
  void write(bool active) override;
  void set_input(bool active) { level_ = active; }
  int rising_edges() const { return rising_edges_; }

 private:
  bool level_ = false;
  int rising_edges_ = 0;
};

}  // namespace calbench::rigs
