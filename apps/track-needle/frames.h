// Where track-needle's frames come from: image files (paths or globs), a
// camera device through the existing capture path (rigs/camera
// CaptureCamera: V4L2 or a numbered image sequence), or the simulated
// camera looking at the ray-traced banded needle over clutter. This file
// and frames.cc use rigs/camera, so they include nothing of libcal/io.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "libcal/camera/image.h"
#include "libcal/camera/lens_model.h"

namespace calbench::track_needle {

struct NamedImage {
  std::string name;
  ImageU8 image;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // The next frame; false at the end. Throws std::runtime_error naming the
  // file or device that fails.
  virtual bool Next(NamedImage* out) = 0;
};

// Paths and glob patterns, in order (a pattern's matches sorted). Throws
// std::runtime_error if a pattern matches nothing.
std::unique_ptr<FrameSource> OpenImageFiles(const std::vector<std::string>& paths_or_globs);

// backend "v4l2" (device /dev/videoN or N) or "image_sequence" (a printf
// pattern); at most num_frames frames.
std::unique_ptr<FrameSource> OpenDevice(const std::string& backend, const std::string& device, int num_frames);

// The simulated camera (lens: the loaded intrinsics) viewing a 1.3 mm
// needle with 1 cm bands over a cluttered background, num_frames poses over
// the paper's ranges (45-60 mm away, 55-85 deg to the optical axis, the
// tip the farther end),
// deterministic in seed.
std::unique_ptr<FrameSource> OpenSimulated(const LensModel& lens, int num_frames, unsigned seed);

// The truth of simulated frame k: the needle's axis (camera frame) and the
// distance from the tip to the first band edge the camera sees (mm).
struct SimulatedTruth {
  Eigen::Vector3d tip_camera, direction_camera;
  double first_visible_edge_mm = 0;
  std::vector<Eigen::Vector2d> visible_edges_px;  // the Q_i an extraction should find
};
SimulatedTruth SimulatedFrameTruth(const LensModel& lens, int k, unsigned seed);

}  // namespace calbench::track_needle
