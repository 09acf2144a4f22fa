// Device lifecycle shared by every rig device, modelled on ros2_control's
// hardware-component life cycle:
//
//   unconfigured --configure()--> inactive --activate()--> active
//        ^                           |  ^                    |
//        +-------cleanup()-----------+  +----deactivate()----+
//
// configure() opens the hardware (an absent device fails here, naming
// itself); activate() enables the driver and allows motion; deactivate()
// stops motion and disables the driver.
#pragma once

#include <stdexcept>
#include <string>

namespace calbench::rigs {

// Any device failure. what() always starts with the device name.
class DeviceError : public std::runtime_error {
 public:
  DeviceError(const std::string& device, const std::string& message)
      : std::runtime_error(device + ": " + message), device_(device) {}
  const std::string& device() const { return device_; }

 private:
  std::string device_;
};

enum class Lifecycle { unconfigured, inactive, active };
const char* ToString(Lifecycle l);

class Device {
 public:
  explicit Device(std::string name) : name_(std::move(name)) {}
  virtual ~Device() = default;
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;

  const std::string& name() const { return name_; }
  Lifecycle lifecycle() const { return lifecycle_; }

  // Transitions; each throws DeviceError when called from the wrong state.
  void configure();
  void activate();
  void deactivate();
  void cleanup();

 protected:
  virtual void on_configure() {}
  virtual void on_activate() {}
  virtual void on_deactivate() {}
  virtual void on_cleanup() {}

  [[noreturn]] void fail(const std::string& message) const;
  // Throws unless active: motion is only allowed after activate().
  void require_active(const char* action) const;

 private:
  void transition(Lifecycle from, Lifecycle to, const char* verb, void (Device::*hook)());

  std::string name_;
  Lifecycle lifecycle_ = Lifecycle::unconfigured;
};

}  // namespace calbench::rigs
