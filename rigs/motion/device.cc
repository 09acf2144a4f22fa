#include "rigs/motion/device.h"

namespace calbench::rigs {

const char* ToString(Lifecycle l) {
  switch (l) {
    case Lifecycle::unconfigured: return "unconfigured";
    case Lifecycle::inactive: return "inactive";
    case Lifecycle::active: return "active";
  }
  return "?";
}

void Device::transition(Lifecycle from, Lifecycle to, const char* verb,
                        void (Device::*hook)()) {
  if (lifecycle_ != from)
    fail(std::string("cannot ") + verb + " while " + ToString(lifecycle_));
  (this->*hook)();  // a throwing hook leaves the state unchanged
  lifecycle_ = to;
}

void Device::configure() {
  transition(Lifecycle::unconfigured, Lifecycle::inactive, "configure", &Device::on_configure);
}
void Device::activate() {
  transition(Lifecycle::inactive, Lifecycle::active, "activate", &Device::on_activate);
}
void Device::deactivate() {
  transition(Lifecycle::active, Lifecycle::inactive, "deactivate", &Device::on_deactivate);
}
void Device::cleanup() {
  transition(Lifecycle::inactive, Lifecycle::unconfigured, "clean up", &Device::on_cleanup);
}

void Device::fail(const std::string& message) const { throw DeviceError(name_, message); }

void Device::require_active(const char* action) const {
  if (lifecycle_ != Lifecycle::active)
    fail(std::string("cannot ") + action + ": device is " + ToString(lifecycle_) +
         " (activate() first)");
}

}  // namespace calbench::rigs
