// Camera device interface: what the protocol runner and the calibration
// tools see of a camera, whether it is a real USB/GigE driver or the
// ray-traced simulated twin (simulated_camera.h).
#pragma once

#include <cstdint>
#include <string>

#include "libcal/camera/image.h"
#include "libcal/camera/lens_model.h"

namespace calbench {

// One grabbed image. timestamp_s is the device (or simulated) capture time;
// sequence counts grabs since activation, so dropped frames show as gaps.
struct Frame {
  ImageU8 image;
  double timestamp_s = 0;
  std::uint64_t sequence = 0;
};

// A camera device. The lifecycle is optional: drivers that need set-up do
// it in Activate(); Grab() on an inactive device activates it implicitly,
// so simple callers may ignore the lifecycle entirely.
class Camera {
 public:
  virtual ~Camera() = default;

  // Stable identifier (serial number or the twin's name), used in
  // provenance records and calibration documents.
  virtual std::string id() const = 0;
  // Imager size in pixels (the full frame Grab() returns).
  virtual ImagerSize imager() const = 0;

  virtual void Activate() { active_ = true; }
  virtual void Deactivate() { active_ = false; }
  bool active() const { return active_; }

  // Blocks until the next frame is available and returns it.
  virtual Frame Grab() = 0;

 protected:
  bool active_ = false;
};

}  // namespace calbench
