#include "rigs/motion/trapezoid.h"

#include <algorithm>
#include <cmath>

namespace calbench::rigs {

TrapezoidProfile::TrapezoidProfile(double distance, double speed, double accel)
    : distance_(distance), accel_(accel) {
  // Peak speed is v unless the move ends before reaching it: v_peak^2 = a d.
  v_peak_ = std::min(speed, std::sqrt(accel * distance));
  t_accel_ = v_peak_ / accel;
  d_accel_ = 0.5 * accel * t_accel_ * t_accel_;
  t_cruise_ = v_peak_ > 0 ? (distance - 2 * d_accel_) / v_peak_ : 0;
}

double TrapezoidProfile::time_at(double s) const {
  s = std::clamp(s, 0.0, distance_);
  if (s <= d_accel_) return std::sqrt(2 * s / accel_);
  if (s <= distance_ - d_accel_) return t_accel_ + (s - d_accel_) / v_peak_;
  const double left = distance_ - s;  // mirror of the acceleration phase
  return duration() - std::sqrt(2 * left / accel_);
}

}  // namespace calbench::rigs
