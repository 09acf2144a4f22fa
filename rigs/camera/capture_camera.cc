#include "rigs/camera/capture_camera.h"

#include <chrono>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "rigs/motion/device.h"

namespace calbench {

struct CaptureCamera::Capture {
  cv::VideoCapture video;
};

namespace {

int ApiPreference(const CaptureCameraConfig& c) {
  if (c.backend == "v4l2") return cv::CAP_V4L2;
  if (c.backend == "image_sequence") return cv::CAP_IMAGES;
  throw rigs::DeviceError(c.name, "unknown camera backend '" + c.backend +
                                      "' (known: v4l2, image_sequence)");
}

bool Read(cv::VideoCapture& video, ImageU8* out) {
  cv::Mat frame, grey;
  if (!video.read(frame) || frame.empty()) return false;
  if (frame.channels() == 1) grey = frame;
  else cv::cvtColor(frame, grey, frame.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  if (grey.depth() != CV_8U) grey.convertTo(grey, CV_8U);
  *out = ImageU8(grey.cols, grey.rows);
  for (int y = 0; y < grey.rows; ++y) {
    const auto* row = grey.ptr<std::uint8_t>(y);
    std::copy(row, row + grey.cols, out->pixels.begin() + std::ptrdiff_t(y) * grey.cols);
  }
  return true;
}

}  // namespace

CaptureCamera::CaptureCamera(const CaptureCameraConfig& config)
    : config_(config), capture_(std::make_unique<Capture>()) {
  const int api = ApiPreference(config_);
  bool opened = false;
  try {
    opened = capture_->video.open(config_.device, api);
  } catch (const cv::Exception& e) {
    throw rigs::DeviceError(config_.name, config_.device + " cannot be opened (" + e.what() + ")");
  }
  if (!opened) {
    throw rigs::DeviceError(config_.name, config_.device + " (" + config_.backend +
                                              ") cannot be opened: check that the camera is "
                                              "connected and readable (permissions, another "
                                              "program using it), or fix the bench file");
  }
  if (config_.width > 0) capture_->video.set(cv::CAP_PROP_FRAME_WIDTH, config_.width);
  if (config_.height > 0) capture_->video.set(cv::CAP_PROP_FRAME_HEIGHT, config_.height);
  imager_ = {int(capture_->video.get(cv::CAP_PROP_FRAME_WIDTH)),
             int(capture_->video.get(cv::CAP_PROP_FRAME_HEIGHT))};
  if (imager_.width <= 0 || imager_.height <= 0) {
    throw rigs::DeviceError(config_.name, config_.device + " opened but reports no frame size");
  }
  active_ = true;
}

CaptureCamera::~CaptureCamera() = default;

Frame CaptureCamera::Grab() {
  Frame f;
  if (!Read(capture_->video, &f.image)) {
    throw rigs::DeviceError(config_.name, config_.device + " stopped delivering frames (unplugged, "
                                                           "or the end of the image sequence)");
  }
  f.timestamp_s = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  f.sequence = sequence_++;
  return f;
}

}  // namespace calbench
