// Injectable time source. Hardware drivers use SteadyClock; simulated twins
// and tests use SimClock, whose sleeps return at once after advancing the
// simulated time, so a 10-minute protocol runs in milliseconds and every run
// sees the same timestamps (deterministic).
#pragma once

#include <atomic>
#include <chrono>

namespace calbench::rigs {

using Nanos = std::chrono::nanoseconds;

class Clock {
 public:
  virtual ~Clock() = default;
  // Time since an arbitrary, fixed origin.
  virtual Nanos now() const = 0;
  // Block until now() >= t (returns at once if t is in the past).
  virtual void sleep_until(Nanos t) = 0;
  void sleep_for(Nanos d) { sleep_until(now() + d); }
  double now_s() const { return std::chrono::duration<double>(now()).count(); }
};

// std::chrono::steady_clock. Sleeps shorter than a scheduler tick spin,
// because step-pulse timing needs microsecond resolution.
class SteadyClock final : public Clock {
 public:
  Nanos now() const override;
  void sleep_until(Nanos t) override;
};

// Simulated time that advances only when someone sleeps (or advance()).
class SimClock final : public Clock {
 public:
  explicit SimClock(Nanos start = Nanos{0}) : now_(start.count()) {}
  Nanos now() const override { return Nanos{now_.load()}; }
  void sleep_until(Nanos t) override;
  void advance(Nanos d) { now_ += d.count(); }

 private:
  std::atomic<Nanos::rep> now_;
};

// Seconds (double) to Nanos, rounded to the nearest nanosecond.
Nanos SecondsToNanos(double s);

}  // namespace calbench::rigs
