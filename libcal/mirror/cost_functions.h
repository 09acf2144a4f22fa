// Ceres cost functions of the mirror calibration, next to the optics they
// implement. A residual is the pixel error of a projected camera-frame
// point. The point is a templated (auto-differentiated) function of the
// pose parameters; the projection is mrcal's, which is not templated, so
// ProjectedPointCost chains mrcal's analytic 2x3 dq/dp with the auto-diff
// 3xN Jacobian of the point.
//
// Pose parameter blocks are 6 doubles: angle-axis rotation (rad), then
// translation (mm), mapping board points into the camera frame.
#pragma once

#include <ceres/autodiff_cost_function.h>
#include <ceres/cost_function.h>
#include <ceres/rotation.h>

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "libcal/camera/lens_model.h"
#include "libcal/mirror/mirror_optics.h"

namespace calbench {

inline constexpr int kPoseBlockSize = 6;

// p = R(pose) B + t(pose) for a templated pose block.
template <typename T>
Eigen::Matrix<T, 3, 1> TransformByPose(const T* pose, const Eigen::Vector3d& point) {
  const T b[3] = {T(point.x()), T(point.y()), T(point.z())};
  T p[3];
  ceres::AngleAxisRotatePoint(pose, b, p);
  return {p[0] + pose[3], p[1] + pose[4], p[2] + pose[5]};
}

// A mirror-board corner seen directly: its camera-frame position.
struct DirectCornerPoint {
  Eigen::Vector3d corner_board;  // in the mirror-board frame

  template <typename T>
  bool operator()(const T* T_camera_mirrorboard, T* point) const {
    Eigen::Map<Eigen::Matrix<T, 3, 1>> out(point);
    out = TransformByPose(T_camera_mirrorboard, corner_board);
    return true;
  }
};

// A transducer-board corner seen in the mirror: its virtual image
// (VirtualPoint) across the mirror whose board pose is the second block.
struct ReflectedCornerPoint {
  Eigen::Vector3d corner_board;  // in the transducer-board frame
  MirrorSpec mirror;
  SlabModel slab = SlabModel::kRefraction;

  template <typename T>
  bool operator()(const T* T_camera_transducerboard, const T* T_camera_mirrorboard,
                  T* point) const {
    const Eigen::Matrix<T, 3, 1> X = TransformByPose(T_camera_transducerboard, corner_board);
    // Mirror normal = the board's z axis = R e_z; labelling guarantees it
    // points away from the camera (n.t > 0).
    const T ez[3] = {T(0), T(0), T(1)};
    T n_raw[3];
    ceres::AngleAxisRotatePoint(T_camera_mirrorboard, ez, n_raw);
    const Eigen::Matrix<T, 3, 1> n(n_raw[0], n_raw[1], n_raw[2]);
    const Eigen::Matrix<T, 3, 1> t(T_camera_mirrorboard[3], T_camera_mirrorboard[4],
                                   T_camera_mirrorboard[5]);
    const T d_front = n.dot(t) + T(mirror.board_thickness_mm);
    Eigen::Map<Eigen::Matrix<T, 3, 1>> out(point);
    out = VirtualPoint<T>(n, d_front, mirror, slab, X);
    return true;
  }
};

// Pixel residual q(p(params)) - observed, p from any 3-output cost function
// over 6-d pose blocks. Fails (Ceres retries a shorter step) for points
// behind the camera.
class ProjectedPointCost : public ceres::CostFunction {
 public:
  ProjectedPointCost(const LensModel* lens, Eigen::Vector2d observed_px,
                     std::unique_ptr<ceres::CostFunction> point, int num_blocks);

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  const LensModel* lens_;
  Eigen::Vector2d observed_px_;
  std::unique_ptr<ceres::CostFunction> point_;
};

// Residual of a mirror-board corner seen directly.
std::unique_ptr<ceres::CostFunction> MakeDirectCornerCost(const LensModel* lens,
                                                          const Eigen::Vector3d& corner_board,
                                                          const Eigen::Vector2d& observed_px);
// Residual of a transducer-board corner seen in the mirror; parameter
// blocks (T_camera_transducerboard, T_camera_mirrorboard).
std::unique_ptr<ceres::CostFunction> MakeReflectedCornerCost(const LensModel* lens,
                                                             const Eigen::Vector3d& corner_board,
                                                             const MirrorSpec& mirror,
                                                             SlabModel slab,
                                                             const Eigen::Vector2d& observed_px);

}  // namespace calbench
