#include "apps/track-needle/frames.h"

#include <glob.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "libcal/camera/opencv_api.h"
#include "rigs/camera/capture_camera.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench::track_needle {

namespace {

std::vector<std::string> Expand(const std::string& pattern) {
  if (pattern.find_first_of("*?[") == std::string::npos) return {pattern};
  glob_t g{};
  std::vector<std::string> out;
  if (glob(pattern.c_str(), 0, nullptr, &g) == 0) {
    for (size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  }
  globfree(&g);
  if (out.empty()) throw std::runtime_error(pattern + ": matches no file");
  std::sort(out.begin(), out.end());
  return out;
}

class ImageFiles : public FrameSource {
 public:
  explicit ImageFiles(std::vector<std::string> files) : files_(std::move(files)) {}
  bool Next(NamedImage* out) override {
    if (next_ >= files_.size()) return false;
    const std::string& f = files_[next_++];
    out->name = f;
    out->image = ReadImage(f);  // throws naming the file
    return true;
  }

 private:
  std::vector<std::string> files_;
  size_t next_ = 0;
};

class CameraFrames : public FrameSource {
 public:
  CameraFrames(std::unique_ptr<Camera> camera, int num_frames) : camera_(std::move(camera)), left_(num_frames) {}
  bool Next(NamedImage* out) override {
    if (left_-- <= 0) return false;
    const Frame f = camera_->Grab();
    out->name = camera_->id() + "#" + std::to_string(f.sequence);
    out->image = f.image;
    return true;
  }

 private:
  std::unique_ptr<Camera> camera_;
  int left_;
};

Needle SimulatedNeedle(int k, unsigned seed) {
  std::mt19937 rng(seed * 7919u + static_cast<unsigned>(k));
  std::uniform_real_distribution<double> u(0, 1);
  const double depth = 45 + 15 * u(rng);
  // 55-85 deg between the needle and the optical axis, the tip the farther
  // end (a transducer-mounted camera looks along the insertion).
  const double angle = M_PI - (55 + 30 * u(rng)) * M_PI / 180;
  const double azimuth = (-20 + 40 * u(rng)) * M_PI / 180;
  // The point 40 mm from the tip: the edges at 30, 40, 50 mm (and more) in view.
  return NeedleThrough(Eigen::Vector3d(-3 + 6 * u(rng), -3 + 6 * u(rng), depth), angle, azimuth, 40);
}

Scene SimulatedScene(int k, unsigned seed) {
  Scene scene;
  scene.AddNeedle(SimulatedNeedle(k, seed));
  scene.AddClutter(RandomClutterPlane(RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 150)),
                                      {-150, -120, 150, 120}, 25, seed + static_cast<unsigned>(k)));
  return scene;
}

class Simulated : public FrameSource {
 public:
  Simulated(const LensModel& lens, int num_frames, unsigned seed)
      : camera_("sim-needle-camera", lens, Options()), frames_(num_frames), seed_(seed) {}
  bool Next(NamedImage* out) override {
    if (k_ >= frames_) return false;
    camera_.SetScene(SimulatedScene(k_, seed_));
    const Frame f = camera_.Grab();
    out->name = "sim-" + std::to_string(k_++);
    out->image = f.image;
    return true;
  }

 private:
  static RenderOptions Options() {
    RenderOptions o;
    // One sample per pixel, 4 x 4 where an edge crosses: the clutter's
    // texture (the cost) is smooth, the needle's edges stay near-exact.
    o.samples_per_axis = 1;
    o.edge_samples_per_axis = 4;
    // Rays bilinear on a 2 px lattice: a quarter of the unprojections; the
    // error grows with the step squared, ~4e-3 px (1e-3 px at 1 px).
    o.ray_lattice_step_px = 2;
    return o;
  }
  SimulatedCamera camera_;
  int frames_, k_ = 0;
  unsigned seed_;
};

}  // namespace

std::unique_ptr<FrameSource> OpenImageFiles(const std::vector<std::string>& paths_or_globs) {
  std::vector<std::string> files;
  for (const std::string& p : paths_or_globs) {
    const std::vector<std::string> e = Expand(p);
    files.insert(files.end(), e.begin(), e.end());
  }
  return std::make_unique<ImageFiles>(std::move(files));
}

std::unique_ptr<FrameSource> OpenDevice(const std::string& backend, const std::string& device, int num_frames) {
  CaptureCameraConfig c;
  c.name = device;
  c.backend = backend;
  c.device = device;
  return std::make_unique<CameraFrames>(std::make_unique<CaptureCamera>(c), num_frames);
}

std::unique_ptr<FrameSource> OpenSimulated(const LensModel& lens, int num_frames, unsigned seed) {
  return std::make_unique<Simulated>(lens, num_frames, seed);
}

SimulatedTruth SimulatedFrameTruth(const LensModel& lens, int k, unsigned seed) {
  SimulatedCamera camera("sim-needle-camera", lens);
  camera.SetScene(SimulatedScene(k, seed));
  const Needle& n = camera.scene().needles.front();
  SimulatedTruth t{n.tip_camera, n.direction_camera, 0, {}};
  bool first = true;
  for (const NeedleEdgeView& e : camera.TrueNeedle(0).edges) {
    if (!e.visible) continue;
    if (first) t.first_visible_edge_mm = e.axial_mm;
    first = false;
    t.visible_edges_px.push_back(e.centreline_pixel);
  }
  return t;
}

}  // namespace calbench::track_needle
