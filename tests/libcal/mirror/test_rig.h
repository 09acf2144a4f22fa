// The synthetic bench the mirror tests share: the needle paper's camera and
// boards, a back-silvered 2 mm mirror, the transducer board beside and
// slightly behind the camera, facing the mirror.
#pragma once

#include <numbers>

#include "libcal/camera/lens_model.h"
#include "libcal/mirror/closed_form.h"
#include "libcal/mirror/simulation.h"

namespace calbench::test {

inline double Deg(double d) { return d * std::numbers::pi / 180.0; }

inline MirrorSpec BackSilvered2mm() {
  return {MirrorSurface::kBackSilvered, 2.0, 1.52, 0.3};
}

// Board centre at (45, 25, 10) mm, printed face towards +z (so its OpenCV z
// axis points to -z), turned and tilted a little so that no axis is special.
inline RigidTransform TrueTransducerBoardPose(const ChessboardGrid& grid) {
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(Deg(30), Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(Deg(180 - 12), Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(Deg(7), Eigen::Vector3d::UnitY()))
                                .toRotationMatrix();
  const Eigen::Vector3d centre(45, 25, 10);
  return {R, centre - R * grid.Centre()};
}

inline MirrorRig StandardRig() {
  MirrorRig rig;
  rig.mirror_board = {5, 7, 5.0};
  rig.transducer_board = {4, 4, 10.0};
  rig.mirror = BackSilvered2mm();
  rig.T_camera_transducerboard = TrueTransducerBoardPose(rig.transducer_board);
  return rig;
}

inline MirrorSetup SetupFor(const MirrorRig& rig, bool with_prior = true) {
  MirrorSetup setup{NeedlePaperCamera(), rig.mirror_board, rig.transducer_board, rig.mirror};
  if (with_prior) {
    // A mounting prior 10 deg and 5 mm off the truth, as a CAD nominal is.
    const RigidTransform off =
        RigidTransform::FromRotationVector(Eigen::Vector3d(Deg(6), Deg(-5), Deg(6)), {3, -4, 0});
    setup.prior = BoardPriorFromPose(off * rig.T_camera_transducerboard, Deg(30));
  }
  return setup;
}

// Detector order for corners given in physical order: apply a symmetry's
// inverse labelling (out[perm[k]] = in[k]), as a detector that starts at
// another corner would report them.
inline std::vector<Eigen::Vector2d> ScrambleAs(const std::vector<Eigen::Vector2d>& physical,
                                               const GridSymmetry& s) {
  std::vector<Eigen::Vector2d> out(physical.size());
  for (std::size_t k = 0; k < physical.size(); ++k) out[std::size_t(s.permutation[k])] = physical[k];
  return out;
}

}  // namespace calbench::test
