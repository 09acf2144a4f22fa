#include "libcal/mirror/closed_form.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace calbench {
namespace {

double Degrees(double rad) { return rad * 180.0 / std::numbers::pi; }

std::string Fixed(double value, int digits = 1) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << value;
  return s.str();
}

ViewOutcome Refuse(const std::string& name, const std::string& why) {
  return {std::nullopt, name + ": " + why};
}

struct Candidate {
  LabelledBoard virtual_board;
  RigidTransform T_camera_board;
  std::string name;
};

// The four (or two) in-plane labellings of the mirrored transducer board,
// each with its unmirrored pose.
std::vector<Candidate> TransducerCandidates(const MirrorSetup& setup, const Plane& front,
                                            const LabelledBoard& virtual_board) {
  std::vector<Candidate> out;
  for (const GridSymmetry& sym : InPlaneSymmetries(setup.transducer_board)) {
    LabelledBoard relabelled = ApplySymmetry(virtual_board, sym);
    const RigidTransform T = UnmirrorBoardPose(setup, front, relabelled.T_camera_board);
    out.push_back({std::move(relabelled), T, sym.name});
  }
  return out;
}

// Picks the candidate consistent with the prior, or explains why none is.
std::optional<Candidate> ResolveLabelling(const MirrorSetup& setup,
                                          const std::vector<Candidate>& candidates,
                                          double* prior_angle, std::string* why) {
  *prior_angle = 0;
  if (candidates.size() == 1) return candidates.front();
  if (!setup.prior) {
    *why = "the transducer board is symmetric (" + std::to_string(candidates.size()) +
           " labellings fit equally well) and no labelling prior was given to choose one";
    return std::nullopt;
  }
  const Candidate* best = nullptr;
  double best_angle = 1e9;
  for (const Candidate& c : candidates) {
    const Eigen::Vector3d x = c.T_camera_board.rotation().col(0);
    const double a = std::acos(std::clamp(x.dot(setup.prior->board_x_camera.normalized()), -1.0, 1.0));
    if (a < best_angle) best_angle = a, best = &c;
  }
  if (best_angle > setup.prior->tolerance_rad) {
    *why = "no labelling of the transducer board has its x axis within " +
           Fixed(Degrees(setup.prior->tolerance_rad)) + " deg of the labelling prior (nearest " +
           Fixed(Degrees(best_angle)) + " deg): check the prior or the board";
    return std::nullopt;
  }
  *prior_angle = best_angle;
  return *best;
}

}  // namespace

BoardPrior BoardPriorFromPose(const RigidTransform& T_camera_transducerboard, double tolerance_rad) {
  return {T_camera_transducerboard.rotation().col(0), tolerance_rad};
}

Plane ReflectingPlaneToward(const Plane& front_surface, const MirrorSpec& spec, SlabModel slab,
                            const Eigen::Vector3d& target) {
  const double cos_theta = front_surface.normal.dot(target) / target.norm();
  return front_surface.Shifted(ReflectingDepth(spec, slab, cos_theta));
}

RigidTransform UnmirrorBoardPose(const MirrorSetup& setup, const Plane& front_surface,
                                 const RigidTransform& T_camera_virtual) {
  const Eigen::Vector3d centre = T_camera_virtual * setup.transducer_board.Centre();
  return UnmirrorPose(ReflectingPlaneToward(front_surface, setup.mirror, setup.slab, centre),
                      T_camera_virtual);
}

ViewOutcome PrepareView(const MirrorSetup& setup, const RawMirrorView& raw) {
  if (!raw.mirror_board_px) return Refuse(raw.name, "mirror board not found");
  const auto mirror = LabelBoardSide(setup.lens, setup.mirror_board, *raw.mirror_board_px,
                                     BoardFacing::kDirect);
  if (!mirror) return Refuse(raw.name, "pose of the mirror board could not be estimated");
  const LabelledBoard mirror_board = CanonicalDirectBoard(setup.mirror_board, *mirror);
  const Plane front = MirrorFrontSurface(mirror_board.T_camera_board, setup.mirror);
  // Checked before the transducer board: a mirror facing the camera often
  // shows no transducer board at all, and the tilt is the thing to fix.
  const double tilt = std::acos(std::clamp(front.normal.z(), -1.0, 1.0));
  if (tilt < setup.min_mirror_tilt_rad) {
    return Refuse(raw.name, "mirror nearly parallel to the image plane (total tilt: normal " +
                                Fixed(Degrees(tilt)) + " deg from the optical axis, need >= " +
                                Fixed(Degrees(setup.min_mirror_tilt_rad)) + " deg): tilt it");
  }
  if (!raw.transducer_board_px) {
    return Refuse(raw.name, "transducer board not found in the mirror");
  }
  const auto virtual_board = LabelBoardSide(setup.lens, setup.transducer_board,
                                            *raw.transducer_board_px, BoardFacing::kMirrored);
  if (!virtual_board) {
    return Refuse(raw.name, "pose of the reflected transducer board could not be estimated");
  }
  std::string why;
  double prior_angle = 0;
  const auto chosen = ResolveLabelling(setup, TransducerCandidates(setup, front, *virtual_board),
                                       &prior_angle, &why);
  if (!chosen) return Refuse(raw.name, why);
  MirrorView view{raw.name,
                  mirror_board.corners_px,
                  chosen->virtual_board.corners_px,
                  mirror_board.T_camera_board,
                  chosen->T_camera_board,
                  front,
                  chosen->name,
                  prior_angle};
  return {std::move(view), ""};
}

RigidTransform CombineViews(std::span<const MirrorView> views) {
  if (views.empty()) throw std::invalid_argument("CombineViews: no views");
  std::vector<RigidTransform> poses;
  for (const MirrorView& v : views) poses.push_back(v.T_camera_transducerboard);
  return AverageTransforms(poses);
}

}  // namespace calbench
