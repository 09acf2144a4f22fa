// The hardware side of a stepper axis: a STEP/DIR/ENABLE driver and the
// axis switches. StepperAxis holds all motion logic (profiles, homing, soft
// limits, backlash, alarms) and talks only to this interface, so the
// simulated twin and the libgpiod driver share that logic.
#pragma once

#include <cstdint>
#include <optional>

namespace calbench::rigs {

// Switch states, true = active (switch pressed), already corrected for
// active-low wiring.
struct AxisInputs {
  bool limit_min = false;
  bool limit_max = false;
  bool home = false;
  bool estop = false;
};

// The key of homing runs (no protocol step of its own is passed to home()).
inline constexpr uint64_t kHomingKey = ~uint64_t{0};

class StepDriver {
 public:
  virtual ~StepDriver() = default;
  // Acquire the hardware; throws DeviceError naming the device (e.g. the
  // gpiochip) if it is absent. close() releases it.
  virtual void open() = 0;
  virtual void close() = 0;
  virtual void enable(bool on) = 0;
  // +1 or -1; returns after the driver's DIR setup time.
  virtual void set_direction(int direction) = 0;
  // One STEP pulse (high time, then low time).
  virtual void step() = 0;
  // Switch states. A switch that went active and back since the last call is
  // reported active once, so a short contact is never missed.
  virtual AxisInputs inputs() = 0;
  // Called before a move's (or homing's) first step with its key
  // (MoveOptions::key; homing uses kHomingKey): a simulated driver keys its
  // noise to it. Hardware ignores it.
  virtual void begin_move(std::optional<uint64_t> /*key*/) {}
  // Called when a move has ended and the settle time has elapsed.
  virtual void settled() {}
};

}  // namespace calbench::rigs
