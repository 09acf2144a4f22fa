#include "rigs/motion/digital_io.h"

namespace calbench::rigs {

void DigitalLine::pulse(Clock& clock, Nanos width) {
  write(true);
  clock.sleep_for(width);
  write(false);
}

void DigitalLine::require_output() {
  require_active("write");
  if (direction_ != Direction::output) fail("cannot write: line is an input");
}

bool SimDigitalLine::read() {
  require_active("read");
  return level_;
}

void SimDigitalLine::write(bool active) {
  require_output();
  if (active && !level_) ++rising_edges_;
  level_ = active;
}

}  // namespace calbench::rigs
