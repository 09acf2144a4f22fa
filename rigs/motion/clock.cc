#include "rigs/motion/clock.h"

#include <cmath>
#include <thread>

namespace calbench::rigs {

Nanos SteadyClock::now() const {
  return std::chrono::duration_cast<Nanos>(
      std::chrono::steady_clock::now().time_since_epoch());
}

void SteadyClock::sleep_until(Nanos t) {
  // The OS sleep overshoots by tens of microseconds; sleep until shortly
  // before the deadline, then spin the rest.
  constexpr Nanos kSpin{100'000};
  Nanos left = t - now();
  if (left > kSpin) std::this_thread::sleep_for(left - kSpin);
  while (now() < t) {
  }
}

void SimClock::sleep_until(Nanos t) {
  Nanos::rep cur = now_.load();
  while (t.count() > cur && !now_.compare_exchange_weak(cur, t.count())) {
  }
}

Nanos SecondsToNanos(double s) { return Nanos{std::llround(s * 1e9)}; }

}  // namespace calbench::rigs
