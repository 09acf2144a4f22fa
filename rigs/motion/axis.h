// Single-axis motion devices. Positions are in the axis unit: millimetres for
// a LinearAxis, radians for a RotaryAxis; speeds in unit/s, accelerations in
// unit/s^2.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "rigs/motion/device.h"

namespace calbench::rigs {

enum class AxisState {
  disabled,  // not active: driver off, motion refused
  unhomed,   // active, but the zero is unknown: only home() is allowed
  idle,      // homed and at rest
  moving,
  alarm,     // limit switch, E-stop or homing failure; latched until reset_alarm()
};
const char* ToString(AxisState s);

// The calibrated range and dynamics of an axis.
struct AxisLimits {
  double soft_min = 0, soft_max = 0;  // moves outside are refused before moving
  double max_speed = 0, max_accel = 0;
};

// Speed / acceleration for one move; 0 means the axis maximum.
struct MoveOptions {
  double speed = 0;
  double accel = 0;
  // Identifies the move (the protocol runner passes the step index), like
  // PositionReference::measure's sample key: a simulated stage draws the
  // move's noise from it, so a resumed run that repeats a move reproduces
  // it exactly. Unset: the twin numbers the move itself (reproducible only
  // within one process). Hardware ignores it.
  std::optional<uint64_t> key;
};

class Axis : public Device {
 public:
  using Device::Device;

  // Finds the home switch and sets the zero. Required after activate() and
  // after every alarm. Throws DeviceError (and latches an alarm) on failure.
  virtual void home() = 0;
  // Blocks until the move ends. Throws DeviceError before moving if the axis
  // is not homed/idle, the target is outside the soft limits, or the
  // speed/acceleration exceed the axis maxima; throws (with the alarm latched)
  // if a limit switch or the E-stop trips during the move.
  virtual void move_absolute(double target, const MoveOptions& options = {}) = 0;
  void move_relative(double delta, const MoveOptions& options = {}) {
    move_absolute(position() + delta, options);
  }
  // Ends a move in progress at the next step (callable from another thread).
  virtual void stop() = 0;
  // Clears a latched alarm; the axis must be homed again. Throws while the
  // cause (E-stop pressed) persists.
  virtual void reset_alarm() = 0;

  // Commanded position (what the axis believes), in axis units.
  virtual double position() const = 0;
  virtual AxisState state() const = 0;
  // Why the alarm latched (empty when not in alarm).
  virtual std::string alarm_reason() const = 0;
  virtual const AxisLimits& limits() const = 0;
  // Smallest commandable increment (one motor step), in axis units.
  virtual double resolution() const = 0;
  // Time the axis waits after each move for vibrations to decay, seconds.
  virtual double settle_time_s() const = 0;
};

// A linear axis: positions in millimetres.
class LinearAxis : public Axis {
 public:
  using Axis::Axis;
};

// A rotary axis: positions in radians.
class RotaryAxis : public Axis {
 public:
  using Axis::Axis;
};

}  // namespace calbench::rigs
