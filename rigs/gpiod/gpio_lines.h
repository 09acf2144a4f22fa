// A small GPIO interface: request lines of one chip by offset, set and get
// logical values, drain edge events. gpio_lines.cc is the only file in
// calbench that includes libgpiod, so moving to libgpiod 2 touches it alone.
#pragma once

#include <memory>
#include <string>

namespace calbench::rigs {

class GpioLines {
 public:
  virtual ~GpioLines() = default;
  // Logical values: true = active (libgpiod inverts active-low lines).
  virtual void request_output(unsigned offset, bool active_low, bool initial) = 0;
  // Input with both-edge event detection.
  virtual void request_input(unsigned offset, bool active_low) = 0;
  virtual void set(unsigned offset, bool active) = 0;
  virtual bool get(unsigned offset) = 0;
  // Reads and discards every pending edge event of the line without
  // blocking; returns how many went active (rising) and inactive (falling).
  // Edges are logical: libgpiod 1.x reports them after active-low inversion.
  struct Edges {
    int rising = 0, falling = 0;
  };
  virtual Edges drain_events(unsigned offset) = 0;
};

// Opens `chip` (a name such as "gpiochip0", a /dev path, a label or a number,
// as libgpiod's lookup accepts). Throws DeviceError naming `device` and the
// chip when it does not exist or cannot be opened. Lines are requested with
// `consumer` as their owner label.
std::unique_ptr<GpioLines> OpenGpioChip(const std::string& device, const std::string& chip,
                                        const std::string& consumer);

}  // namespace calbench::rigs
