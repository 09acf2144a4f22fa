// Simulated twin of a stepper stage: the physical carriage (backlash, lost
// steps, switches, jitter), a StepDriver driving it, and a laser
// interferometer twin that observes it. SimCarriage is also what the libgpiod
// stand-in in tests/rigs/gpiod wires its lines to, so both back-ends move the
// same mechanics.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "rigs/motion/clock.h"
#include "rigs/motion/reference.h"
#include "rigs/motion/step_driver.h"
#include "rigs/motion/stepper_axis.h"

namespace calbench::rigs {

// Physical truth of a simulated stage; every fault is a field here so a bench
// file can inject it. Units as the axis (mm or rad).
struct SimStageConfig {
  double steps_per_unit = 0;     // true motor steps per unit (may differ from calibration)
  double backlash = 0;           // lost motion on reversal
  double speed_limit = 0;        // steps faster than this are lost; 0 = none
  double lost_step_fraction = 1; // fraction of over-speed steps lost
  double position_noise = 0;     // 1-sigma carriage jitter drawn at each settle (keyed to the move)
  double home_switch = 0;        // home switch active at or below this (or above, see home_side)
  int home_side = -1;            // -1: active for x <= home_switch; +1: x >= home_switch
  double limit_min = -1e300;     // min limit switch active at x <= limit_min
  double limit_max = 1e300;      // max limit switch active at x >= limit_max
  double start_position = 0;     // true carriage position at power-up
  bool estop = false;            // E-stop pressed at power-up
  int64_t estop_after_steps = 0; // > 0: E-stop gets pressed after this many motor steps
  bool absent = false;           // the device is missing: configure() fails
  uint64_t seed = 1;
};

// The mechanics: motor steps drive a carriage through a lead screw with
// backlash (dead band of width `backlash` centred on the motor position).
class SimCarriage {
 public:
  explicit SimCarriage(SimStageConfig config);

  // Starts the move identified by key (MoveOptions::key): the jitter it
  // comes to rest with depends only on (seed, key), its lost-step draws on
  // (seed, key, step number within the move), so a move repeated by a
  // resumed run ends where it ended the first time. An unkeyed move is
  // keyed by the number of unkeyed moves before it.
  void begin_move(std::optional<uint64_t> key);
  // One motor step in direction dir (+1/-1) at simulated time t_s seconds.
  void step(int dir, double t_s);
  // Draws a new jitter value (the carriage came to rest).
  void settle();

  double position() const { return carriage_ + jitter_; }  // true position
  double motor_position() const { return motor_steps_ / config_.steps_per_unit; }
  int64_t lost_steps() const { return lost_steps_; }
  AxisInputs inputs() const;
  void set_estop(bool pressed) { estop_ = pressed; }
  // Fault: the E-stop is pressed once n more motor steps have been made.
  void set_estop_after_steps(int64_t n) { estop_countdown_ = n; }
  const SimStageConfig& config() const { return config_; }

 private:
  SimStageConfig config_;
  int64_t motor_steps_ = 0;
  double carriage_ = 0, jitter_ = 0;
  double last_step_t_ = -1e300;
  int64_t lost_steps_ = 0;
  uint64_t move_key_ = 0, draws_in_move_ = 0, unkeyed_moves_ = 0;  // see begin_move
  bool estop_ = false;
  int64_t estop_countdown_ = 0;
};

// StepDriver over a SimCarriage; steps are ignored while disabled (no torque).
class SimStepDriver final : public StepDriver {
 public:
  SimStepDriver(std::string name, std::shared_ptr<SimCarriage> carriage,
                std::shared_ptr<Clock> clock);
  void open() override;
  void close() override {}
  void enable(bool on) override { enabled_ = on; }
  void set_direction(int direction) override { direction_ = direction; }
  void step() override;
  void begin_move(std::optional<uint64_t> key) override { carriage_->begin_move(key); }
  AxisInputs inputs() override { return carriage_->inputs(); }
  void settled() override { carriage_->settle(); }

 private:
  std::string name_;
  std::shared_ptr<SimCarriage> carriage_;
  std::shared_ptr<Clock> clock_;
  bool enabled_ = false;
  int direction_ = 1;
};

// Laser-interferometer twin: the true carriage position plus Gaussian noise
// that depends only on (seed, sample key).
class SimInterferometer final : public PositionReference {
 public:
  SimInterferometer(std::string name, std::shared_ptr<const SimCarriage> carriage,
                    double noise_sigma, uint64_t seed);
  double measure(uint64_t sample_key) override;

 private:
  std::shared_ptr<const SimCarriage> carriage_;
  double noise_sigma_;
  uint64_t seed_;
};

// A simulated stepper axis and the carriage it drives (for tests and the
// interferometer twin).
template <class Base>
struct SimStage {
  std::shared_ptr<SimCarriage> carriage;
  std::unique_ptr<StepperAxis<Base>> axis;
};
template <class Base>
SimStage<Base> MakeSimStage(const std::string& name, const StepperConfig& calibration,
                            const SimStageConfig& physics, std::shared_ptr<Clock> clock);

}  // namespace calbench::rigs
