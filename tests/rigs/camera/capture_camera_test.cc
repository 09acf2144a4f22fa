// CaptureCamera without camera hardware: an absent V4L2 device is an error
// naming it, and an image sequence replays frame by frame, exactly, until
// it ends (again an error naming the device).
#include "rigs/camera/capture_camera.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <unistd.h>

#include "libcal/camera/opencv_api.h"
#include "rigs/motion/device.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;

TEST(CaptureCamera, AbsentV4l2DeviceIsAnErrorNamingIt) {
  try {
    CaptureCamera cam({"bench_camera", "v4l2", "/dev/video-calbench-absent", 0, 0});
    FAIL() << "opened an absent device";
  } catch (const rigs::DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("bench_camera"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/dev/video-calbench-absent"), std::string::npos) << e.what();
  }
}

TEST(CaptureCamera, UnknownBackendIsAnError) {
  EXPECT_THROW(CaptureCamera({"bench_camera", "gige", "192.168.0.10", 0, 0}), rigs::DeviceError);
}

TEST(CaptureCamera, ImageSequenceReplaysEveryFrameExactlyThenStops) {
  const fs::path dir = fs::temp_directory_path() / ("calbench-capture-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<ImageU8> frames;
  for (int k = 0; k < 3; ++k) {
    ImageU8 im(64, 48);
    for (int y = 0; y < 48; ++y)
      for (int x = 0; x < 64; ++x) im.at(x, y) = std::uint8_t((x * 3 + y * 5 + 40 * k) % 256);
    char name[32];
    std::snprintf(name, sizeof name, "view%02d.png", k);
    WriteImage((dir / name).string(), im);
    frames.push_back(im);
  }
  CaptureCamera cam({"replay", "image_sequence", (dir / "view%02d.png").string(), 0, 0});
  EXPECT_EQ(cam.imager().width, 64);
  EXPECT_EQ(cam.imager().height, 48);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const Frame f = cam.Grab();
    EXPECT_EQ(f.sequence, k);
    EXPECT_EQ(f.image.pixels, frames[k].pixels) << "frame " << k;
  }
  EXPECT_THROW(cam.Grab(), rigs::DeviceError);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace calbench
