// A reference measurement of an axis position (laser interferometer, ...),
// the "actual position" of ISO 230-2.
#pragma once

#include <cstdint>

#include "rigs/motion/device.h"

namespace calbench::rigs {

class PositionReference : public Device {
 public:
  using Device::Device;
  // Measured position in axis units. sample_key identifies the sample (the
  // protocol step), so a simulated reference can make its noise reproducible.
  virtual double measure(uint64_t sample_key) = 0;
};

}  // namespace calbench::rigs
