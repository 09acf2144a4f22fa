#include "libcal/mirror/simulation.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace calbench {
namespace {

bool InsideImager(const LensModel& lens, const Eigen::Vector3d& p, double margin_px) {
  if (!(p.z() > 1)) return false;
  const Eigen::Vector2d q = lens.Project(p);
  return q.x() >= margin_px && q.y() >= margin_px && q.x() <= lens.imager().width - 1 - margin_px &&
         q.y() <= lens.imager().height - 1 - margin_px;
}

// The mirror frame for normal n (away from the camera) through point h,
// rolled about the normal, with the reflective region's centre at h.
RigidTransform MirrorFrameAt(const MirrorRig& rig, const Eigen::Vector3d& n,
                             const Eigen::Vector3d& h, double roll) {
  const Eigen::Vector3d z = -n;
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX().dot(z) * z;
  x = Eigen::AngleAxisd(roll, z) * x.normalized();
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  const MirrorRect& r = rig.reflective_region;
  const Eigen::Vector3d anchor(0.5 * (r.x_min + r.x_max), 0.5 * (r.y_min + r.y_max), 0);
  return {R, h - R * anchor};
}

bool ViewIsValid(const LensModel& lens, const MirrorRig& rig, const RigidTransform& T_camera_mirror,
                 const MirrorPoseOptions& options) {
  const RigidTransform T_cm = T_camera_mirror * rig.T_mirror_mirrorboard();
  for (const Eigen::Vector3d& p : rig.mirror_board.ObjectPoints()) {
    if (!InsideImager(lens, T_cm * p, options.margin_px)) return false;
  }
  const Plane front = MirrorFrontSurface(T_cm, rig.mirror);
  if (std::acos(std::clamp(front.normal.z(), -1.0, 1.0)) < options.min_tilt_rad) return false;
  const RigidTransform T_mirror_camera = T_camera_mirror.inverse();
  for (const Eigen::Vector3d& p : rig.transducer_board.ObjectPoints()) {
    const Eigen::Vector3d X = rig.T_camera_transducerboard * p;
    if (front.SignedDistance(X) > -1) return false;  // must be on the camera's side
    const Eigen::Vector3d Xv = VirtualPoint(front, rig.mirror, SlabModel::kRefraction, X);
    double s = 0;
    if (!IntersectRay(front, Eigen::Vector3d::Zero(), Xv, &s)) return false;
    const Eigen::Vector3d hit = T_mirror_camera * (s * Xv);  // s is along Xv itself
    if (!rig.reflective_region.Contains(hit.x(), hit.y(), options.margin_mm)) return false;
    if (!InsideImager(lens, Xv, options.margin_px)) return false;
  }
  return true;
}

}  // namespace

RigidTransform MirrorRig::T_mirror_mirrorboard() const {
  return {Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix(),
          {mirror_board_origin_mm.x(), mirror_board_origin_mm.y(), mirror.board_thickness_mm}};
}

std::vector<RigidTransform> GenerateMirrorPoses(const LensModel& lens, const MirrorRig& rig,
                                                const MirrorPoseOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> u01(0, 1);
  const Eigen::Vector3d board_centre =
      rig.T_camera_transducerboard * rig.transducer_board.Centre();
  std::vector<RigidTransform> poses;
  for (int attempt = 0; attempt < options.max_attempts && int(poses.size()) < options.num_poses;
       ++attempt) {
    // Pick where the reflected board should appear, then the mirror normal
    // that makes it appear there: the bisector of the two ray directions.
    const Eigen::Vector2d pixel(lens.imager().width * (0.15 + 0.7 * u01(rng)),
                                lens.imager().height * (0.15 + 0.7 * u01(rng)));
    const Eigen::Vector3d u = lens.Unproject(pixel);
    const double s = options.min_distance_mm +
                     (options.max_distance_mm - options.min_distance_mm) * u01(rng);
    const Eigen::Vector3d h = s * u;
    const Eigen::Vector3d n = (u - (board_centre - h).normalized()).normalized();
    const double roll = options.max_roll_rad * (2 * u01(rng) - 1);
    const RigidTransform T_camera_mirror = MirrorFrameAt(rig, n, h, roll);
    if (ViewIsValid(lens, rig, T_camera_mirror, options)) poses.push_back(T_camera_mirror);
  }
  if (int(poses.size()) < options.num_poses) {
    throw std::runtime_error("GenerateMirrorPoses: only " + std::to_string(poses.size()) +
                             " valid mirror poses found; check the rig layout");
  }
  return poses;
}

RawMirrorView ProjectMirrorView(const LensModel& lens, const MirrorRig& rig,
                                const RigidTransform& T_camera_mirror, SlabModel slab,
                                std::string name) {
  const RigidTransform T_cm = T_camera_mirror * rig.T_mirror_mirrorboard();
  const Plane front = MirrorFrontSurface(T_cm, rig.mirror);
  RawMirrorView view;
  view.name = std::move(name);
  view.mirror_board_px.emplace();
  view.transducer_board_px.emplace();
  for (const Eigen::Vector3d& p : rig.mirror_board.ObjectPoints()) {
    view.mirror_board_px->push_back(lens.Project(T_cm * p));
  }
  for (const Eigen::Vector3d& p : rig.transducer_board.ObjectPoints()) {
    const Eigen::Vector3d X = rig.T_camera_transducerboard * p;
    view.transducer_board_px->push_back(lens.Project(VirtualPoint(front, rig.mirror, slab, X)));
  }
  return view;
}

void AddCornerNoise(double sigma_px, std::mt19937_64& rng, RawMirrorView* view) {
  std::normal_distribution<double> noise(0, sigma_px);
  for (auto* corners : {&view->mirror_board_px, &view->transducer_board_px}) {
    if (!*corners) continue;
    for (Eigen::Vector2d& q : **corners) q += Eigen::Vector2d(noise(rng), noise(rng));
  }
}

}  // namespace calbench
