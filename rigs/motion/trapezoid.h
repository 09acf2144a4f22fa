// Trapezoidal velocity profile over a move of known length: accelerate at a,
// cruise at v, decelerate at a (a triangle when the move is too short to
// reach v). Shared by the step generator of every stepper axis and by the
// protocol time estimate, so both agree on how long a move takes.
#pragma once

namespace calbench::rigs {

class TrapezoidProfile {
 public:
  // distance >= 0, speed > 0, accel > 0 (any consistent units).
  TrapezoidProfile(double distance, double speed, double accel);

  double duration() const { return 2 * t_accel_ + t_cruise_; }
  // Time at which the profile has covered distance s (0 <= s <= distance).
  double time_at(double s) const;
  double peak_speed() const { return v_peak_; }

 private:
  double distance_, accel_, v_peak_, d_accel_, t_accel_, t_cruise_;
};

}  // namespace calbench::rigs
