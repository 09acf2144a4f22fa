#include "rigs/camera/pose_generator.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <stdexcept>

namespace calbench {
namespace {

// Image anchors as fractions of the imager: centre, 4 corners, 4 edges.
constexpr std::array<std::array<double, 2>, 9> kAnchors = {{{0.5, 0.5},
                                                            {0.1, 0.1},
                                                            {0.9, 0.1},
                                                            {0.9, 0.9},
                                                            {0.1, 0.9},
                                                            {0.5, 0.1},
                                                            {0.9, 0.5},
                                                            {0.5, 0.9},
                                                            {0.1, 0.5}}};

// Points that must be in view: the corners and the printed outline.
std::vector<Eigen::Vector3d> CheckPoints(const std::vector<Eigen::Vector3d>& corners,
                                         const Rect2& e) {
  std::vector<Eigen::Vector3d> pts = corners;
  pts.emplace_back(e.x_min, e.y_min, 0);
  pts.emplace_back(e.x_max, e.y_min, 0);
  pts.emplace_back(e.x_max, e.y_max, 0);
  pts.emplace_back(e.x_min, e.y_max, 0);
  return pts;
}

// Fraction of points in front of the camera and inside the imager by margin.
double FractionInside(const LensModel& cam, const RigidTransform& T,
                      const std::vector<Eigen::Vector3d>& pts, double margin) {
  const ImagerSize im = cam.imager();
  int n = 0;
  for (const Eigen::Vector3d& p : pts) {
    const Eigen::Vector3d pc = T * p;
    if (pc.z() <= 0) continue;
    const Eigen::Vector2d q = cam.Project(pc);
    n += q.x() >= -0.5 + margin && q.y() >= -0.5 + margin && q.x() <= im.width - 0.5 - margin &&
         q.y() <= im.height - 0.5 - margin;
  }
  return double(n) / double(pts.size());
}

// Board rotation: facing the camera (which face: view_from_plus_z), tilted
// about the board's x and y axes and rolled about its normal.
Eigen::Matrix3d BoardRotation(double tilt_x, double tilt_y, double roll, bool plus_z) {
  const Eigen::Matrix3d facing =
      plus_z ? Eigen::Matrix3d(Eigen::Vector3d(1, -1, -1).asDiagonal()) : Eigen::Matrix3d::Identity();
  return facing * ExpSO3(Eigen::Vector3d(tilt_x, 0, 0)) * ExpSO3(Eigen::Vector3d(0, tilt_y, 0)) *
         ExpSO3(Eigen::Vector3d(0, 0, roll));
}

void DefaultDistances(const LensModel& cam, const Rect2& e, PoseGeneratorOptions* o) {
  const double board = std::max(e.x_max - e.x_min, e.y_max - e.y_min);
  const double width = cam.imager().width;
  if (o->min_distance_mm <= 0) o->min_distance_mm = cam.fx() * board / (0.8 * width);
  if (o->max_distance_mm <= 0) o->max_distance_mm = cam.fx() * board / (0.35 * width);
  if (o->max_distance_mm < o->min_distance_mm) std::swap(o->min_distance_mm, o->max_distance_mm);
}

}  // namespace

double TiltAngle(const RigidTransform& T_camera_board) {
  const double c = std::abs(T_camera_board.rotation().col(2).z());
  return std::acos(std::min(1.0, c));
}

std::vector<RigidTransform> GeneratePoses(const LensModel& camera,
                                          const std::vector<Eigen::Vector3d>& corners_object,
                                          const Rect2& extent,
                                          const PoseGeneratorOptions& options_in) {
  if (corners_object.empty()) throw std::invalid_argument("GeneratePoses: no corners");
  PoseGeneratorOptions o = options_in;
  DefaultDistances(camera, extent, &o);
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), u01(0.0, 1.0);
  const std::vector<Eigen::Vector3d> pts = CheckPoints(corners_object, extent);
  const Eigen::Vector3d centre(0.5 * (extent.x_min + extent.x_max),
                               0.5 * (extent.y_min + extent.y_max), 0);
  const ImagerSize im = camera.imager();
  const int num_partial =
      o.require_full_view ? 0 : int(std::lround(o.partial_fraction * o.num_poses));

  std::vector<RigidTransform> poses;
  for (int k = 0; k < o.num_poses; ++k) {
    // Spread partial views evenly through the sequence.
    const bool partial = num_partial > 0 && (k * num_partial) / o.num_poses !=
                                                ((k + 1) * num_partial) / o.num_poses;
    const auto& anchor = kAnchors[std::size_t(k) % kAnchors.size()];
    RigidTransform best;
    double best_score = -1;
    // Rejection sampling: random tilt/roll/distance at the anchor, pulled
    // towards the centre and pushed back as attempts fail.
    for (int attempt = 0; attempt < 400; ++attempt) {
      const double pull = std::min(1.0, attempt / 200.0);
      double fx = anchor[0], fy = anchor[1];
      if (partial) {
        // Push past the image edge, less far as attempts fail, so part of
        // the board is cut. The centre anchor borrows an edge direction.
        double ox = fx - 0.5, oy = fy - 0.5;
        if (ox == 0 && oy == 0) ox = (k % 2 ? -0.4 : 0.4);
        const double push = 1.7 - 0.8 * pull + 0.1 * unit(rng);
        fx = 0.5 + ox * push;
        fy = 0.5 + oy * push;
      } else {
        fx = 0.5 + (fx - 0.5) * (1 - 0.7 * pull) + 0.04 * unit(rng);
        fy = 0.5 + (fy - 0.5) * (1 - 0.7 * pull) + 0.04 * unit(rng);
      }
      const double dist = o.min_distance_mm + (o.max_distance_mm - o.min_distance_mm) *
                                                  std::min(1.0, u01(rng) + 0.5 * pull);
      const double tx = o.max_tilt_rad * unit(rng), ty = o.max_tilt_rad * unit(rng);
      const double roll = o.max_roll_rad * unit(rng);
      const Eigen::Matrix3d R = BoardRotation(tx, ty, roll, o.view_from_plus_z);
      const Eigen::Vector3d ray =
          camera.Unproject(Eigen::Vector2d(fx * (im.width - 1), fy * (im.height - 1)));
      const Eigen::Vector3d t = ray / ray.z() * dist - R * centre;  // board centre on the ray
      const RigidTransform T(R, t);
      const double inside = FractionInside(camera, T, pts, o.margin_px);
      // Full views need every point in; partial ones between 30 % and 85 %.
      const double score = partial ? (inside >= 0.3 && inside <= 0.85 ? 1.0 : 0.0) : inside;
      if (score > best_score) {
        best_score = score;
        best = T;
      }
      if (score >= 1.0) break;
    }
    poses.push_back(best);
  }
  return poses;
}

std::vector<RigidTransform> GeneratePoses(const LensModel& camera, const TargetPattern& pattern,
                                          const PoseGeneratorOptions& options) {
  PoseGeneratorOptions o = options;
  o.view_from_plus_z = std::holds_alternative<AprilGridPattern>(pattern);
  return GeneratePoses(camera, CornerPoints(pattern), Extent(pattern), o);
}

}  // namespace calbench
