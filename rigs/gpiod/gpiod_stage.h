// STEP/DIR/ENABLE stepper driver (e.g. DRV8825) with limit, home and E-stop
// switches on GPIO lines. All motion logic is StepperAxis's; this file only
// turns steps into pulses and lines into AxisInputs.
#pragma once

#include <memory>
#include <string>

#include "rigs/gpiod/gpio_lines.h"
#include "rigs/motion/clock.h"
#include "rigs/motion/step_driver.h"

namespace calbench::rigs {

struct GpiodLineOffsets {
  unsigned step = 0, dir = 0, enable = 0;         // outputs
  unsigned limit_min = 0, limit_max = 0, home = 0, estop = 0;  // inputs
};

// Pulse timing. Defaults are 2x the DRV8825 data-sheet minimums (STEP high
// >= 1.9 us, STEP low >= 1.9 us, DIR setup >= 650 ns) for margin against
// slow edges and level shifters.
struct PulseTiming {
  Nanos step_high{3800};
  Nanos step_low{3800};
  Nanos dir_setup{1300};
};

struct GpiodStageConfig {
  std::string chip;
  GpiodLineOffsets lines;
  // Lines wired active-low (DRV8825 ENABLE is; NC switches often are).
  bool enable_active_low = false, dir_active_low = false, step_active_low = false;
  bool limit_min_active_low = false, limit_max_active_low = false;
  bool home_active_low = false, estop_active_low = false;
  PulseTiming pulse;
  std::string consumer = "calbench";
  // Sets the flag for a line named as in the bench file ("enable", "estop",
  // ...); false for an unknown name.
  bool set_active_low(const std::string& line);
};

// Opens the chip on open() (throws DeviceError naming the device and chip if
// absent). Pulse delays use `clock` (SteadyClock on hardware). Input levels
// are cached and refreshed when edge events arrive; a switch that toggled
// since the last poll is reported active once.
std::unique_ptr<StepDriver> MakeGpiodStepDriver(const std::string& device,
                                                const GpiodStageConfig& config,
                                                std::shared_ptr<Clock> clock);

}  // namespace calbench::rigs
