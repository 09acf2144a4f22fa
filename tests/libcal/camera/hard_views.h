// The hard detection set: a 1920 x 1080 wide-angle camera (88 deg
// horizontal field of view, strong barrel distortion) looking at the
// 10 x 7 30 mm chessboard in typical poses, tilted steeply (65-70 deg),
// partly outside the image, and absent. Ray-traced by the simulated twin
// with 2 x 2 supersampling (cheap: ~1 s per view) and sensor noise; used by
// the detection tests and bench_detection.
#pragma once

#include <string>
#include <vector>

#include "libcal/camera/detection.h"
#include "libcal/camera/lens_model.h"
#include "rigs/camera/scene.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench::hardviews {

inline constexpr int kCols = 10, kRows = 7;
inline const ChessboardPattern kBoard{kCols, kRows, 30, 30};
inline const ChessboardSpec kSpec{kCols, kRows, 30};

inline LensModel WideAngleCamera() {
  return LensModel("LENSMODEL_OPENCV5", {1000, 1000, 959.5, 539.5, -0.28, 0.09, 0.0005, -0.0003, -0.012},
                   {1920, 1080});
}

struct HardView {
  std::string name;
  bool board_present = true;
  double tilt_x_deg = 0, tilt_y_deg = 0, roll_deg = 0;
  double anchor_x = 0.5, anchor_y = 0.5;  // board centre, as fractions of the imager
  double distance_mm = 600;
};

// The set, typical views first. "partial" has about a third of the board
// outside the image; "absent" shows the background only.
inline std::vector<HardView> Views() {
  return {{"typical-00.png", true, 15, -10, 5, 0.5, 0.5, 600},
          {"typical-01.png", true, -25, 30, -10, 0.32, 0.38, 560},
          {"typical-02.png", true, 30, 20, 15, 0.7, 0.65, 650},
          {"steep70.png", true, 70, 0, 0, 0.5, 0.5, 480},
          {"steep65.png", true, 0, 65, 10, 0.6, 0.45, 520},
          {"partial.png", true, 15, 15, 0, 0.97, 0.5, 560},
          {"absent.png", false}};
}

inline RigidTransform PoseOf(const HardView& v, const LensModel& camera) {
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  const Eigen::Matrix3d R = ExpSO3({v.tilt_x_deg * kDeg, 0, 0}) * ExpSO3({0, v.tilt_y_deg * kDeg, 0}) *
                            ExpSO3({0, 0, v.roll_deg * kDeg});
  const Rect2 e = Extent(kBoard);
  const Eigen::Vector3d centre(0.5 * (e.x_min + e.x_max), 0.5 * (e.y_min + e.y_max), 0);
  const ImagerSize im = camera.imager();
  const Eigen::Vector3d ray =
      camera.Unproject(Eigen::Vector2d(v.anchor_x * (im.width - 1), v.anchor_y * (im.height - 1)));
  return {R, ray / ray.z() * v.distance_mm - R * centre};
}

struct RenderedView {
  HardView view;
  ImageU8 image;
  std::vector<Eigen::Vector2d> truth;  // OpenCV's corner order; empty if absent
  int visible_corners = 0;
};

inline std::vector<RenderedView> Render() {
  RenderOptions o;
  o.samples_per_axis = 2;
  o.vignetting_cos_power = 1;
  o.blur_sigma_px = 0.7;
  SimulatedCamera cam("wide", WideAngleCamera(), o);
  std::vector<RenderedView> out;
  std::uint64_t seed = 11;
  for (const HardView& v : Views()) {
    Scene scene;
    if (v.board_present) scene.AddTarget(kBoard, PoseOf(v, cam.model()));
    cam.SetScene(scene);
    RenderedView r{v, cam.ApplySensor(cam.RenderIrradiance(), seed++), {}, 0};
    if (v.board_present) {
      for (const CornerView& c : cam.TrueCorners(0).direct) {
        r.truth.push_back(c.pixel);
        r.visible_corners += c.visible;
      }
    }
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace calbench::hardviews
