// The libgpiod 1.6 C++ binding (gpiod.hpp) behind the GpioLines interface.
#include "rigs/gpiod/gpio_lines.h"

#include <chrono>
#include <gpiod.hpp>
#include <map>
#include <system_error>

#include "rigs/motion/device.h"

namespace calbench::rigs {

namespace {

class LibgpiodLines final : public GpioLines {
 public:
  LibgpiodLines(std::string device, std::string chip, std::string consumer)
      : device_(std::move(device)), chip_name_(std::move(chip)), consumer_(std::move(consumer)) {
    try {
      chip_.open(chip_name_, ::gpiod::chip::OPEN_LOOKUP);
    } catch (const std::exception& e) {
      fail("gpiochip \"" + chip_name_ + "\" not available", e);
    }
  }

  ~LibgpiodLines() override {
    for (auto& [offset, line] : lines_) {
      try {
        line.release();
      } catch (...) {
      }
    }
  }

  void request_output(unsigned offset, bool active_low, bool initial) override {
    request(offset, ::gpiod::line_request::DIRECTION_OUTPUT, active_low, initial);
  }
  void request_input(unsigned offset, bool active_low) override {
    request(offset, ::gpiod::line_request::EVENT_BOTH_EDGES, active_low, false);
  }

  void set(unsigned offset, bool active) override {
    try {
      line(offset).set_value(active ? 1 : 0);
    } catch (const std::exception& e) {
      fail("cannot set " + where(offset), e);
    }
  }

  bool get(unsigned offset) override {
    try {
      return line(offset).get_value() != 0;
    } catch (const std::exception& e) {
      fail("cannot read " + where(offset), e);
    }
  }

  Edges drain_events(unsigned offset) override {
    try {
      ::gpiod::line& l = line(offset);
      Edges e;
      while (l.event_wait(std::chrono::nanoseconds{0})) {
        if (l.event_read().event_type == ::gpiod::line_event::RISING_EDGE)
          ++e.rising;
        else
          ++e.falling;
      }
      return e;
    } catch (const std::exception& e) {
      fail("cannot read events of " + where(offset), e);
    }
  }

 private:
  [[noreturn]] void fail(const std::string& what, const std::exception& e) const {
    throw DeviceError(device_, what + ": " + e.what());
  }
  std::string where(unsigned offset) const {
    return chip_name_ + " line " + std::to_string(offset);
  }
  ::gpiod::line& line(unsigned offset) { return lines_.at(offset); }

  void request(unsigned offset, int type, bool active_low, bool initial) {
    try {
      ::gpiod::line l = chip_.get_line(offset);
      ::gpiod::line_request r{consumer_, type,
                              active_low ? ::gpiod::line_request::FLAG_ACTIVE_LOW : 0};
      l.request(r, initial ? 1 : 0);
      lines_[offset] = l;
    } catch (const std::exception& e) {
      fail("cannot request " + where(offset), e);
    }
  }

  std::string device_, chip_name_, consumer_;
  ::gpiod::chip chip_;
  std::map<unsigned, ::gpiod::line> lines_;
};

}  // namespace

std::unique_ptr<GpioLines> OpenGpioChip(const std::string& device, const std::string& chip,
                                        const std::string& consumer) {
  return std::make_unique<LibgpiodLines>(device, chip, consumer);
}

}  // namespace calbench::rigs
