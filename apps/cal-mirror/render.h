// The bridge from a mirror bench (libcal/mirror/simulation.h) to the
// ray-traced simulated camera (rigs/camera). Kept in its own translation
// unit: rigs/camera and libcal/io both declare calbench::Frame, Camera and
// Target, so no file may include both; this header includes neither.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "libcal/camera/image.h"
#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"
#include "libcal/mirror/simulation.h"

namespace calbench {

struct BenchRenderSettings {
  int samples_per_axis = 3;
  double blur_sigma_px = 0.7;
  double read_noise_grey = 2.0;  // sensor noise sigma, grey levels
};

// What to put in a rendered scene (bad-input images leave parts out).
struct SceneContents {
  bool mirror_board = true;
  bool transducer_board = true;
};

// Renders the irradiance of each mirror pose once; sensor noise is applied
// per seed, so many noisy trials cost one rendering.
class MirrorBenchRenderer {
 public:
  MirrorBenchRenderer(const LensModel& lens, const MirrorRig& rig, BenchRenderSettings settings);
  ~MirrorBenchRenderer();

  // Renders and caches the noise-free images of these poses (T_camera_mirror).
  void Render(const std::vector<RigidTransform>& mirror_poses, SceneContents contents = {});
  int size() const;
  // Cached image i with sensor noise drawn from seed.
  ImageU8 Image(int i, std::uint64_t seed) const;
  // The renderer's own truth: true pixels of the transducer board's corners
  // seen via the mirror in image i (for checking the forward model).
  std::vector<Eigen::Vector2d> TrueReflectedCorners(int i) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace calbench
