// Simulated needle images for the extraction tests and benchmark: the
// needle paper's camera (1288 x 964) looking at a banded needle in front of
// a cluttered plane, with the needle's truth.
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>

#include "libcal/camera/lens_model.h"
#include "rigs/camera/scene.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench::test {

struct NeedleShot {
  double depth_mm = 45;          // z of the axis point imaged near the centre
  double angle_deg = 60;         // needle to optical axis (tip away from the camera)
  double azimuth_deg = 10;       // turn about the optical axis
  double tip_to_point_mm = 35;   // along the needle, tip to that point
  Eigen::Vector2d offset_mm = Eigen::Vector2d::Zero();  // of that point, x and y
  std::uint64_t clutter_seed = 1;
  bool with_needle = true;
};

// Moderate supersampling (3 x 3, no edge resampling): 1 s per 1288 x 964
// frame; the coverage error it leaves at an edge averages out over the
// tens of pixels the extraction combines.
inline RenderOptions NeedleRenderOptions() {
  RenderOptions o;
  o.samples_per_axis = 2;
  o.edge_samples_per_axis = 0;
  o.read_noise_sigma = 2.0;
  o.electrons_per_grey = 4;
  return o;
}

inline Scene NeedleScene(const NeedleShot& shot) {
  Scene scene;
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  scene.AddClutter(RandomClutterPlane(RigidTransform(R, Eigen::Vector3d(0, 0, 110)),
                                      {-80, -60, 80, 60}, 40, shot.clutter_seed));
  if (shot.with_needle) {
    const double deg = M_PI / 180;
    const Eigen::Vector3d point(shot.offset_mm.x(), shot.offset_mm.y(), shot.depth_mm);
    // The tip points away from the camera, as seen from a transducer-mounted
    // camera: the needle runs towards -x in the image for azimuth 0.
    scene.AddNeedle(NeedleThrough(point, M_PI - shot.angle_deg * deg, M_PI + shot.azimuth_deg * deg,
                                  shot.tip_to_point_mm));
  }
  return scene;
}

}  // namespace calbench::test
