// The ray-traced simulated twin of a camera: renders a Scene through the
// true lens model (any mrcal model) and reports the true projections of
// every target corner, so detectors and solvers can be scored against
// ground truth.
//
// Rendering: every pixel (i, j) covers [i-1/2, i+1/2] x [j-1/2, j+1/2]
// (pixel centres at integer coordinates, as mrcal/OpenCV) and is sampled at
// n x n positions i + (k+0.5)/n - 0.5. Pixels whose samples disagree (an
// edge crosses them) are optionally resampled at a finer grid, which makes
// the edge coverage near-exact. Rays are unprojected once per camera with
// LensModel::Unproject on a lattice of pixel positions; sample rays are
// bilinear in that lattice (the lens is smooth: the interpolation error is
// below 1e-3 px, see scene_test.cc). Rays are traced through the
// scene (nearest hit, mirrors reflect, back-silvered glass refracts),
// shaded with black/white albedo, averaged, blurred (Gaussian optics),
// vignetted; the sensor then adds shot and read noise and quantises to 8 bit.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "libcal/camera/lens_model.h"
#include "rigs/camera/camera.h"
#include "rigs/camera/scene.h"

namespace calbench {

// Noise-free irradiance in grey levels (float), row-major.
struct ImageF32 {
  int width = 0;
  int height = 0;
  std::vector<float> pixels;
  ImageF32() = default;
  ImageF32(int w, int h, float fill = 0)
      : width(w), height(h), pixels(std::size_t(w) * std::size_t(h), fill) {}
  float& at(int x, int y) { return pixels[std::size_t(y) * std::size_t(width) + std::size_t(x)]; }
  float at(int x, int y) const { return pixels[std::size_t(y) * std::size_t(width) + std::size_t(x)]; }
};

struct RenderOptions {
  int samples_per_axis = 4;       // n: n x n samples per pixel (>= 1)
  int edge_samples_per_axis = 0;  // resample edge pixels at m x m (0 = off)
  double ray_lattice_step_px = 1;  // unprojection lattice spacing (1 = pixel corners)

  double illumination = 230;  // grey level of albedo 1 on the optical axis
  double black_albedo = 0.08;
  double white_albedo = 0.92;
  int max_bounces = 4;  // mirror reflections per ray before giving up (background)

  double blur_sigma_px = 0.6;  // Gaussian optical blur (0 = none)
  // Vignetting gain cos(theta)^cos_power * (1 + a r^2 + b r^4), theta the
  // ray angle to the optical axis, r the distance from (cx, cy) over the
  // half diagonal.
  double vignetting_cos_power = 4;
  double vignetting_a = 0;
  double vignetting_b = 0;

  double read_noise_sigma = 2.0;  // grey levels
  double electrons_per_grey = 0;  // shot noise: var = grey / gain (0 = off)
  std::uint64_t seed = 1;         // Grab() uses seed + sequence

  double frame_rate_hz = 30;  // simulated timestamps
};

// The true image position of one target corner.
struct CornerView {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  // In front of the camera, inside the imager by the margin, not occluded
  // (and, via a mirror, seen inside the mirror's reflective region).
  bool visible = false;
};

struct TrueCornerViews {
  std::vector<CornerView> direct;                   // [corner id]
  std::vector<std::vector<CornerView>> via_mirror;  // [mirror index][corner id]
};

// The truth about one band edge of a needle in the scene.
struct NeedleEdgeView {
  double axial_mm = 0;  // from the tip (Needle::EdgePositionsMm)
  // The edge circle's centre on the axis: the P_i of the pose (eq. 2).
  Eigen::Vector3d axis_point_camera = Eigen::Vector3d::Zero();
  Eigen::Vector2d axis_pixel = Eigen::Vector2d::Zero();  // its projection
  // Where the visible edge crosses the image of the axis: the front point
  // of the edge circle in the plane of the axis and the camera centre. This
  // is the Q_i an image-based extraction finds; it lies on the image of the
  // axis, displaced from axis_pixel by about f r |cos(needle, ray)| / depth
  // along it (the band edge is a circle of radius r seen at an angle).
  Eigen::Vector3d front_point_camera = Eigen::Vector3d::Zero();
  Eigen::Vector2d centreline_pixel = Eigen::Vector2d::Zero();
  bool to_black = false;  // going from the tip, the needle turns black here
  // In front of the camera, centreline_pixel inside the imager by the
  // margin and the front point not hidden by another object.
  bool visible = false;
};

struct TrueNeedleView {
  Line3 axis;                          // the needle's 3-D line, camera frame
  std::vector<NeedleEdgeView> edges;   // every band edge, from the tip
};

class SimulatedCamera : public Camera {
 public:
  // Cheap: the ray lattice is unprojected by PrepareRays() or the first
  // render, not here (TrueCorners needs no rays).
  SimulatedCamera(std::string id, LensModel model, RenderOptions options = {});

  // Unprojects the ray lattice now: the one-off cost (~1 s for a megapixel
  // camera with an iteratively unprojected model). Twins with the same lens
  // model, intrinsics, imager and lattice step share one immutable lattice
  // within the process. Not thread-safe; call it before rendering from
  // several threads.
  void PrepareRays() const;

  std::string id() const override { return id_; }
  ImagerSize imager() const override { return model_.imager(); }
  const LensModel& model() const { return model_; }
  const RenderOptions& options() const { return options_; }
  // Changes rendering options; the ray lattice is kept unless
  // ray_lattice_step_px changes.
  void SetOptions(const RenderOptions& options);

  // Throws std::invalid_argument for an invalid scene (ValidateScene).
  void SetScene(Scene scene);
  const Scene& scene() const { return scene_; }

  // RenderIrradiance + ApplySensor(seed + sequence), timestamped at
  // sequence / frame_rate_hz. The irradiance is cached until SetScene.
  Frame Grab() override;

  // Noise-free rendering: supersampled, blurred, vignetted; grey levels.
  ImageF32 RenderIrradiance() const;
  // Shot + read noise and 8-bit quantisation, deterministic in seed.
  ImageU8 ApplySensor(const ImageF32& irradiance, std::uint64_t seed) const;

  // True projections of the corners of scene().targets[object_index],
  // directly and through every mirror. margin_px: distance the corner must
  // keep from the imager border to count as visible.
  TrueCornerViews TrueCorners(int object_index, double margin_px = 3) const;

  // Truth for scene().needles[needle_index]: its axis and every band edge
  // (direct view only).
  TrueNeedleView TrueNeedle(int needle_index, double margin_px = 3) const;

 private:
  struct Tracer;
  struct RayLattice;
  void ComputeVignetting() const;
  void RenderRows(int y0, int y1, ImageF32* out) const;

  std::string id_;
  LensModel model_;
  RenderOptions options_;
  Scene scene_;
  mutable std::shared_ptr<const RayLattice> lattice_;  // null until PrepareRays
  mutable std::vector<float> vignetting_;             // per-pixel gain, with the lattice
  ImageF32 cached_irradiance_;
  std::uint64_t sequence_ = 0;
};

}  // namespace calbench
