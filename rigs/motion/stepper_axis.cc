#include "rigs/motion/stepper_axis.h"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "rigs/motion/trapezoid.h"

namespace calbench::rigs {

namespace {
std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}
}  // namespace

const char* ToString(AxisState s) {
  switch (s) {
    case AxisState::disabled: return "disabled";
    case AxisState::unhomed: return "unhomed";
    case AxisState::idle: return "idle";
    case AxisState::moving: return "moving";
    case AxisState::alarm: return "alarm";
  }
  return "?";
}

void ValidateStepperConfig(const std::string& name, const StepperConfig& c) {
  auto need = [&](bool ok, const std::string& what) {
    if (!ok) throw DeviceError(name, "invalid configuration: " + what);
  };
  need(c.steps_per_unit > 0, "steps per unit must be > 0");
  need(c.limits.soft_min < c.limits.soft_max, "soft_min must be < soft_max");
  need(c.limits.max_speed > 0 && c.limits.max_accel > 0, "max speed and acceleration must be > 0");
  need(std::abs(c.homing.direction) == 1, "homing direction must be +1 or -1");
  need(c.homing.seek_speed > 0 && c.homing.approach_speed > 0, "homing speeds must be > 0");
  need(c.homing.seek_speed <= c.limits.max_speed && c.homing.approach_speed <= c.homing.seek_speed,
       "homing speeds must satisfy approach <= seek <= max speed");
  need(c.homing.retract > 0 && c.homing.backoff >= 0, "homing retract must be > 0");
  need(std::abs(c.backlash.final_direction) == 1, "backlash final direction must be +1 or -1");
  need(!c.backlash.compensate || c.backlash.takeup > 0, "backlash takeup must be > 0");
}

template <class Base>
StepperAxis<Base>::StepperAxis(std::string name, StepperConfig config,
                               std::unique_ptr<StepDriver> driver, std::shared_ptr<Clock> clock)
    : Base(std::move(name)), config_(config), driver_(std::move(driver)), clock_(std::move(clock)) {
  ValidateStepperConfig(this->name(), config_);
}

template <class Base>
StepperAxis<Base>::~StepperAxis() {
  // Never leave a motor energised behind a destroyed object.
  try {
    if (this->lifecycle() == Lifecycle::active) driver_->enable(false);
    if (this->lifecycle() != Lifecycle::unconfigured) driver_->close();
  } catch (...) {
  }
}

template <class Base>
void StepperAxis<Base>::on_configure() {
  driver_->open();
}

template <class Base>
void StepperAxis<Base>::on_activate() {
  driver_->enable(true);
  // A de-energised stepper may have been moved by hand: the zero is lost.
  state_ = AxisState::unhomed;
  if (driver_->inputs().estop) raise_alarm("E-stop is pressed");
}

template <class Base>
void StepperAxis<Base>::on_deactivate() {
  stop_requested_ = true;
  driver_->enable(false);
  state_ = AxisState::disabled;
}

template <class Base>
int64_t StepperAxis<Base>::to_steps(double units) const {
  return std::llround(units * config_.steps_per_unit);
}

template <class Base>
void StepperAxis<Base>::raise_alarm(const std::string& reason) {
  state_ = AxisState::alarm;
  alarm_reason_ = reason;
  throw DeviceError(this->name(), "alarm: " + reason + " (reset_alarm() and home again)");
}

template <class Base>
void StepperAxis<Base>::reset_alarm() {
  this->require_active("reset alarm");
  if (state_ != AxisState::alarm) return;
  if (driver_->inputs().estop) this->fail("cannot reset alarm: E-stop is still pressed");
  driver_->enable(true);
  alarm_reason_.clear();
  state_ = AxisState::unhomed;
}

template <class Base>
void StepperAxis<Base>::require_idle(const char* action) const {
  this->require_active(action);
  const AxisState s = state_;
  if (s == AxisState::idle) return;
  if (s == AxisState::unhomed) this->fail(std::string("cannot ") + action + ": not homed (home() first)");
  if (s == AxisState::alarm)
    this->fail(std::string("cannot ") + action + ": alarm latched (" + alarm_reason_ + ")");
  this->fail(std::string("cannot ") + action + ": axis is " + ToString(s));
}

template <class Base>
void StepperAxis<Base>::check_move(double target, double speed, double accel) const {
  const AxisLimits& l = config_.limits;
  const double tol = 0.5 / config_.steps_per_unit;  // targets are rounded to a step
  if (!(target >= l.soft_min - tol && target <= l.soft_max + tol))
    this->fail("target " + Num(target) + " outside soft limits [" + Num(l.soft_min) + ", " +
               Num(l.soft_max) + "]");
  if (!(speed > 0 && speed <= l.max_speed))
    this->fail("speed " + Num(speed) + " outside (0, " + Num(l.max_speed) + "]");
  if (!(accel > 0 && accel <= l.max_accel))
    this->fail("acceleration " + Num(accel) + " outside (0, " + Num(l.max_accel) + "]");
}

template <class Base>
void StepperAxis<Base>::move_absolute(double target, const MoveOptions& o) {
  require_idle("move");
  const double speed = o.speed > 0 ? o.speed : config_.limits.max_speed;
  const double accel = o.accel > 0 ? o.accel : config_.limits.max_accel;
  check_move(target, speed, accel);
  const int64_t goal = to_steps(target);
  const BacklashConfig& b = config_.backlash;
  const int dir = goal > steps_ ? 1 : goal < steps_ ? -1 : 0;
  // Check the overshoot point too, so a refused move never starts.
  const int64_t takeup_point = goal - b.final_direction * to_steps(b.takeup);
  const bool overshoot = b.compensate && dir == -b.final_direction;
  if (overshoot) check_move(takeup_point / config_.steps_per_unit, speed, accel);

  state_ = AxisState::moving;
  stop_requested_ = false;
  driver_->begin_move(o.key);
  if (overshoot) move_to_steps(takeup_point, speed, accel);
  if (!stop_requested_) move_to_steps(goal, speed, accel);
  settle();
  state_ = AxisState::idle;
}

template <class Base>
void StepperAxis<Base>::move_to_steps(int64_t target, double speed, double accel) {
  const int64_t n = std::llabs(target - steps_);
  if (n == 0) return;
  run_steps(target > steps_ ? 1 : -1, n, speed, accel, nullptr);
}

template <class Base>
void StepperAxis<Base>::check_inputs(int dir, const AxisInputs& in) {
  if (in.estop) {
    driver_->enable(false);  // E-stop removes motor power at once
    raise_alarm("E-stop pressed");
  }
  if (dir > 0 && in.limit_max) raise_alarm("max limit switch hit");
  if (dir < 0 && in.limit_min) raise_alarm("min limit switch hit");
}

template <class Base>
int64_t StepperAxis<Base>::run_steps(int dir, int64_t n, double speed, double accel,
                                     const StopWhen& stop_when) {
  if (dir != direction_) {
    driver_->set_direction(dir);
    direction_ = dir;
  }
  const double spu = config_.steps_per_unit;
  const TrapezoidProfile profile(static_cast<double>(n), speed * spu, accel * spu);
  const Nanos t0 = clock_->now();
  for (int64_t k = 0; k < n; ++k) {
    const AxisInputs in = driver_->inputs();
    check_inputs(dir, in);
    if (stop_requested_ || (stop_when && stop_when(in))) return k;
    // Step k+1 is issued when the profile reaches it, so back-to-back runs
    // (homing phases, backlash take-up) each start from rest.
    clock_->sleep_until(t0 + SecondsToNanos(profile.time_at(static_cast<double>(k + 1))));
    driver_->step();
    steps_ += dir;
  }
  const AxisInputs in = driver_->inputs();
  check_inputs(dir, in);
  return n;
}

template <class Base>
void StepperAxis<Base>::settle() {
  clock_->sleep_for(SecondsToNanos(config_.settle_time_s));
  driver_->settled();
}

template <class Base>
void StepperAxis<Base>::home() {
  this->require_active("home");
  if (state_ == AxisState::alarm)
    this->fail("cannot home: alarm latched (" + alarm_reason_ + "); reset_alarm() first");
  if (state_ == AxisState::moving) this->fail("cannot home: axis is moving");
  state_ = AxisState::moving;
  stop_requested_ = false;
  driver_->begin_move(kHomingKey);
  if (!run_homing()) {  // stopped part-way: the zero is still unknown
    state_ = AxisState::unhomed;
    return;
  }
  steps_ = to_steps(config_.homing.home_position);  // latch
  settle();
  state_ = AxisState::idle;
}

template <class Base>
bool StepperAxis<Base>::run_homing() {
  const HomingConfig& h = config_.homing;
  const AxisLimits& l = config_.limits;
  const double accel = l.max_accel;
  const int d = h.direction;
  const auto on_switch = [](const AxisInputs& in) { return in.home; };
  const auto off_switch = [](const AxisInputs& in) { return !in.home; };
  const int64_t range = to_steps(h.max_seek > 0 ? h.max_seek : 1.1 * (l.soft_max - l.soft_min));
  // Each phase returns the steps done; a phase that ran its full length
  // without meeting its condition is a fault.
  const auto phase = [&](int dir, int64_t n, double speed, const StopWhen& until,
                         const char* fault) {
    const bool completed = run_steps(dir, n, speed, accel, until) == n;
    if (stop_requested_) return false;
    if (completed && fault) raise_alarm(fault);
    return true;
  };
  // 1. Starting on the switch: leave it, then go a little further.
  if (driver_->inputs().home) {
    if (!phase(-d, range, h.seek_speed, off_switch, "homing: home switch does not release (stuck?)") ||
        !phase(-d, to_steps(h.backoff), h.seek_speed, nullptr, nullptr))
      return false;
  }
  // 2. Fast seek, 3. retract, 4. slow approach: the step that makes the
  // switch active is the edge.
  if (!phase(d, range, h.seek_speed, on_switch, "homing: home switch not found") ||
      !phase(-d, to_steps(h.retract), h.seek_speed, nullptr, nullptr))
    return false;
  if (driver_->inputs().home) raise_alarm("homing: home switch still active after retract");
  return phase(d, to_steps(2 * h.retract), h.approach_speed, on_switch,
               "homing: home switch not found on slow approach");
}

template class StepperAxis<LinearAxis>;
template class StepperAxis<RotaryAxis>;

}  // namespace calbench::rigs
