// Synthetic mirror benches: physically plausible mirror poses and the exact
// corner projections the forward model (VirtualPoint) predicts for them.
// Pure computation; the ray-traced rendering of the same bench lives with
// the simulated camera (rigs/camera), which shares these poses.
//
// Mirror frame (as rigs/camera's Mirror): the front glass surface is z = 0,
// the reflecting side faces +z (towards the camera), the glass spans
// [-width/2, width/2] x [-height/2, height/2]. The mirror board is glued to
// the front glass: its printed face lies at z = +board_thickness, its
// (OpenCV) z axis points into the mirror.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"
#include "libcal/mirror/board_labelling.h"
#include "libcal/mirror/closed_form.h"
#include "libcal/mirror/mirror_optics.h"

namespace calbench {

// An axis-aligned rectangle in the mirror frame's z = 0 plane (mm).
struct MirrorRect {
  double x_min = 0, y_min = 0, x_max = 0, y_max = 0;
  bool Contains(double x, double y, double margin = 0) const {
    return x >= x_min + margin && x <= x_max - margin && y >= y_min + margin &&
           y <= y_max - margin;
  }
};

// The physical bench: what a bench file describes.
struct MirrorRig {
  RigidTransform T_camera_transducerboard;  // ground truth
  ChessboardGrid mirror_board;
  ChessboardGrid transducer_board;
  MirrorSpec mirror;
  double mirror_width_mm = 140;
  double mirror_height_mm = 110;
  // Where the mirror board's first inner corner sits in the mirror frame
  // (x, y); the board's x axis is the mirror's x, its y axis the mirror's -y.
  Eigen::Vector2d mirror_board_origin_mm{-50, 15};
  // The silvered area that stays visible beside the board; reflections of
  // the transducer board must land inside it.
  MirrorRect reflective_region{-18, -55, 70, 55};
  // White borders of the printed boards beyond their outer squares (only
  // rendering needs them).
  double mirror_board_margin_mm = 2;
  double transducer_board_margin_mm = 5;

  // T_mirror_mirrorboard from the layout above.
  RigidTransform T_mirror_mirrorboard() const;
};

struct MirrorPoseOptions {
  int num_poses = 10;
  // Camera-to-mirror distance along the ray to the reflected board centre.
  double min_distance_mm = 120;
  double max_distance_mm = 170;
  double min_tilt_rad = 0.13962634015954636;  // 8 deg from the optical axis
  double max_roll_rad = 0.2617993877991494;   // 15 deg about the normal
  double margin_px = 25;   // corners at least this far inside the imager
  double margin_mm = 3;    // reflection hits at least this far inside the region
  std::uint64_t seed = 1;
  int max_attempts = 200000;
};

// T_camera_mirror poses in which both boards are fully visible and the
// reflected transducer board lies in the reflective region. Deterministic
// in options.seed. Throws std::runtime_error if the geometry admits too
// few poses within max_attempts.
std::vector<RigidTransform> GenerateMirrorPoses(const LensModel& lens, const MirrorRig& rig,
                                                const MirrorPoseOptions& options = {});

// Exact corner pixels (physical labels, no noise) of both boards with the
// mirror at T_camera_mirror, through the forward model with `slab`.
RawMirrorView ProjectMirrorView(const LensModel& lens, const MirrorRig& rig,
                                const RigidTransform& T_camera_mirror, SlabModel slab,
                                std::string name);

// Adds independent Gaussian noise (sigma_px per axis) to every corner.
void AddCornerNoise(double sigma_px, std::mt19937_64& rng, RawMirrorView* view);

}  // namespace calbench
