#include "rigs/motion/sim_stage.h"

#include <cmath>

#include "rigs/motion/noise.h"

namespace calbench::rigs {

namespace {
// Noise streams (HashGaussian stream ids).
constexpr uint64_t kJitterStream = 1, kLostStepStream = 2, kInterferometerStream = 3;
// Keys of unkeyed moves, kept apart from step indices.
constexpr uint64_t kUnkeyedMoveStream = 4;
}  // namespace

SimCarriage::SimCarriage(SimStageConfig config)
    : config_(config), estop_(config.estop), estop_countdown_(config.estop_after_steps) {
  motor_steps_ = std::llround(config_.start_position * config_.steps_per_unit);
  carriage_ = config_.start_position;
}

void SimCarriage::begin_move(std::optional<uint64_t> key) {
  move_key_ = key ? *key : KeyedStream(kUnkeyedMoveStream, unkeyed_moves_++);
  draws_in_move_ = 0;
}

void SimCarriage::step(int dir, double t_s) {
  const double rate = 1.0 / (t_s - last_step_t_);
  last_step_t_ = t_s;
  const bool over_speed =
      config_.speed_limit > 0 && rate > config_.speed_limit * config_.steps_per_unit * (1 + 1e-9);
  if (over_speed &&
      HashUniform(config_.seed, KeyedStream(kLostStepStream, move_key_), draws_in_move_++) <
          config_.lost_step_fraction) {
    ++lost_steps_;  // the rotor slipped: the motor does not advance
    return;
  }
  motor_steps_ += dir;
  if (estop_countdown_ > 0 && --estop_countdown_ == 0) estop_ = true;
  // The nut follows the screw only once the dead band is crossed.
  const double m = motor_position(), half = 0.5 * config_.backlash;
  if (m - carriage_ > half) carriage_ = m - half;
  if (carriage_ - m > half) carriage_ = m + half;
}

void SimCarriage::settle() {
  // One rest per move: the jitter does not depend on how many steps the
  // move lost on the way.
  jitter_ = config_.position_noise * HashGaussian(config_.seed, kJitterStream, move_key_);
}

AxisInputs SimCarriage::inputs() const {
  AxisInputs in;
  in.limit_min = carriage_ <= config_.limit_min;
  in.limit_max = carriage_ >= config_.limit_max;
  in.home = config_.home_side < 0 ? carriage_ <= config_.home_switch
                                  : carriage_ >= config_.home_switch;
  in.estop = estop_;
  return in;
}

SimStepDriver::SimStepDriver(std::string name, std::shared_ptr<SimCarriage> carriage,
                             std::shared_ptr<Clock> clock)
    : name_(std::move(name)), carriage_(std::move(carriage)), clock_(std::move(clock)) {}

void SimStepDriver::open() {
  if (carriage_->config().absent) throw DeviceError(name_, "simulated device marked absent");
}

void SimStepDriver::step() {
  if (enabled_) carriage_->step(direction_, clock_->now_s());
}

SimInterferometer::SimInterferometer(std::string name,
                                     std::shared_ptr<const SimCarriage> carriage,
                                     double noise_sigma, uint64_t seed)
    : PositionReference(std::move(name)),
      carriage_(std::move(carriage)),
      noise_sigma_(noise_sigma),
      seed_(seed) {}

double SimInterferometer::measure(uint64_t sample_key) {
  require_active("measure");
  return carriage_->position() +
         noise_sigma_ * HashGaussian(seed_, kInterferometerStream, sample_key);
}

template <class Base>
SimStage<Base> MakeSimStage(const std::string& name, const StepperConfig& calibration,
                            const SimStageConfig& physics, std::shared_ptr<Clock> clock) {
  SimStage<Base> s;
  s.carriage = std::make_shared<SimCarriage>(physics);
  s.axis = std::make_unique<StepperAxis<Base>>(
      name, calibration, std::make_unique<SimStepDriver>(name, s.carriage, clock), clock);
  return s;
}

template SimStage<LinearAxis> MakeSimStage<LinearAxis>(const std::string&, const StepperConfig&,
                                                       const SimStageConfig&,
                                                       std::shared_ptr<Clock>);
template SimStage<RotaryAxis> MakeSimStage<RotaryAxis>(const std::string&, const StepperConfig&,
                                                       const SimStageConfig&,
                                                       std::shared_ptr<Clock>);

}  // namespace calbench::rigs
