// A stepper-motor axis: the motion logic common to the simulated stage and
// the libgpiod driver. Steps are timed by a trapezoidal profile against an
// injected Clock; the hardware is reached only through a StepDriver.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "rigs/motion/axis.h"
#include "rigs/motion/clock.h"
#include "rigs/motion/step_driver.h"

namespace calbench::rigs {

// Homing: back off if on the switch, seek fast towards it, retract, approach
// slowly, latch the edge and call that position home_position.
struct HomingConfig {
  int direction = -1;          // towards the home switch
  double seek_speed = 10;      // unit/s
  double approach_speed = 0.5; // unit/s; the latch resolution depends on it
  double backoff = 2;          // distance beyond the switch edge when starting on it
  double retract = 1;          // distance moved off the switch between seek and approach
  double max_seek = 0;         // give up after this distance; 0 = soft range + 10 %
  double home_position = 0;    // axis coordinate assigned to the latched edge
};

// Backlash take-up: when enabled, every move ends travelling in
// final_direction; a move arriving from the other side first overshoots the
// target by takeup, so the lead-screw flank in contact is always the same.
struct BacklashConfig {
  bool compensate = false;
  int final_direction = +1;
  double takeup = 0;  // unit; must exceed the backlash
};

struct StepperConfig {
  double steps_per_unit = 0;  // motor steps per mm (or per rad)
  AxisLimits limits;
  double settle_time_s = 0;
  HomingConfig homing;
  BacklashConfig backlash;
};

// Validates a StepperConfig; throws DeviceError naming the device.
void ValidateStepperConfig(const std::string& name, const StepperConfig& config);

template <class Base>  // LinearAxis or RotaryAxis
class StepperAxis final : public Base {
 public:
  StepperAxis(std::string name, StepperConfig config, std::unique_ptr<StepDriver> driver,
              std::shared_ptr<Clock> clock);
  ~StepperAxis() override;

  void home() override;
  void move_absolute(double target, const MoveOptions& options = {}) override;
  void stop() override { stop_requested_ = true; }
  void reset_alarm() override;

  double position() const override { return steps_ / config_.steps_per_unit; }
  AxisState state() const override { return state_; }
  std::string alarm_reason() const override { return alarm_reason_; }
  const AxisLimits& limits() const override { return config_.limits; }
  double resolution() const override { return 1.0 / config_.steps_per_unit; }
  double settle_time_s() const override { return config_.settle_time_s; }
  const StepperConfig& config() const { return config_; }
  StepDriver& driver() { return *driver_; }

 private:
  // Ends a step run early when it returns true (checked before each step).
  using StopWhen = std::function<bool(const AxisInputs&)>;

  void on_configure() override;
  void on_activate() override;
  void on_deactivate() override;
  void on_cleanup() override { driver_->close(); }

  void require_idle(const char* action) const;
  void check_move(double target, double speed, double accel) const;
  void move_to_steps(int64_t target, double speed, double accel);
  // Runs up to n steps in direction dir; returns the number done.
  int64_t run_steps(int dir, int64_t n, double speed, double accel, const StopWhen& stop_when);
  void check_inputs(int dir, const AxisInputs& in);
  [[noreturn]] void raise_alarm(const std::string& reason);
  void settle();
  // Homing phases 1-4; false if stop() interrupted them.
  bool run_homing();
  int64_t to_steps(double units) const;

  StepperConfig config_;
  std::unique_ptr<StepDriver> driver_;
  std::shared_ptr<Clock> clock_;
  std::atomic<AxisState> state_{AxisState::disabled};
  std::atomic<bool> stop_requested_{false};
  std::string alarm_reason_;
  int64_t steps_ = 0;  // commanded position in motor steps
  int direction_ = 0;  // last DIR output, 0 = never set
};

using StepperLinearAxis = StepperAxis<LinearAxis>;
using StepperRotaryAxis = StepperAxis<RotaryAxis>;
extern template class StepperAxis<LinearAxis>;
extern template class StepperAxis<RotaryAxis>;

}  // namespace calbench::rigs
