// A real camera read through OpenCV's video capture: a V4L2 device (USB/UVC
// cameras, frame grabbers with a V4L2 driver), or a numbered image sequence
// replayed as if it were one (recorded bench sessions, tests). The only
// file in calbench that uses OpenCV's videoio module.
#pragma once

#include <memory>
#include <string>

#include "rigs/camera/camera.h"

namespace calbench {

struct CaptureCameraConfig {
  std::string name;  // the bench's device name, used in messages and as id()
  // "v4l2": device is /dev/videoN (or N); "image_sequence": device is a
  // printf pattern such as /data/view%02d.png, frames in order.
  std::string backend = "v4l2";
  std::string device;
  int width = 0, height = 0;  // requested frame size; 0 = the device's default
};

class CaptureCamera : public Camera {
 public:
  // Opens the device. Throws rigs::DeviceError naming it if it cannot be
  // opened or delivers no frame: a configured camera that is absent is an
  // error, never a silent fall-back.
  explicit CaptureCamera(const CaptureCameraConfig& config);
  ~CaptureCamera() override;

  std::string id() const override { return config_.name; }
  ImagerSize imager() const override { return imager_; }
  // The next frame as 8-bit grey. Throws rigs::DeviceError if the camera
  // stops delivering (unplugged, end of the sequence).
  Frame Grab() override;

 private:
  struct Capture;
  CaptureCameraConfig config_;
  std::unique_ptr<Capture> capture_;
  ImagerSize imager_;
  std::uint64_t sequence_ = 0;
};

}  // namespace calbench
