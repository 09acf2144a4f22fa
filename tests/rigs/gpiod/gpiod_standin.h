// Control side of the libgpiod stand-in (libgpiod_standin.so). The stand-in
// defines the libgpiod 1.6 C functions that the unmodified Debian
// libgpiodcxx calls; loaded with LD_PRELOAD they replace the real ones, and
// the "board" behind them is one chip whose lines are wired to a SimCarriage:
// STEP pulses (with ENABLE asserted) move it, and it drives the limit, home
// and E-stop inputs, raising edge events when they change.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "rigs/motion/sim_stage.h"

namespace calbench::rigs::standin {

// Line offsets on the simulated chip and the physical polarity of the wiring
// (true = the signal is active when the physical level is low).
struct Wiring {
  std::string chip = "calbench-sim";  // also matches "/dev/calbench-sim" and label
  unsigned num_lines = 16;
  unsigned step = 2, dir = 3, enable = 4, limit_min = 7, limit_max = 8, home = 9, estop = 10;
  bool enable_active_low = true;  // DRV8825 nENBL
  bool estop_active_low = true;   // normally-closed mushroom button
};

// Narrowest observed timings, in seconds of the `now` clock.
struct PulseStats {
  int64_t pulses = 0;
  double min_high = 1e9, min_low = 1e9, min_dir_setup = 1e9;
};

// Rebuilds the board: a new carriage from `physics`, all lines released.
// `now` gives the time in seconds (the test's simulated clock).
SimCarriage& Reset(const Wiring& wiring, const SimStageConfig& physics,
                   std::function<double()> now);
SimCarriage& Carriage();
PulseStats Stats();
bool MotorEnabled();
// Number of chips currently open (every open must be closed).
int OpenChips();

}  // namespace calbench::rigs::standin
