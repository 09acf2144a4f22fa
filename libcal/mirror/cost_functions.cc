#include "libcal/mirror/cost_functions.h"

#include <array>

namespace calbench {

ProjectedPointCost::ProjectedPointCost(const LensModel* lens, Eigen::Vector2d observed_px,
                                       std::unique_ptr<ceres::CostFunction> point,
                                       int num_blocks)
    : lens_(lens), observed_px_(std::move(observed_px)), point_(std::move(point)) {
  set_num_residuals(2);
  mutable_parameter_block_sizes()->assign(std::size_t(num_blocks), kPoseBlockSize);
}

bool ProjectedPointCost::Evaluate(double const* const* parameters, double* residuals,
                                  double** jacobians) const {
  constexpr int kMaxBlocks = 2;
  const std::size_t blocks = parameter_block_sizes().size();
  std::array<Eigen::Matrix<double, 3, kPoseBlockSize, Eigen::RowMajor>, kMaxBlocks> dp;
  std::array<double*, kMaxBlocks> dp_ptr{};
  for (std::size_t i = 0; i < blocks; ++i) {
    dp_ptr[i] = (jacobians && jacobians[i]) ? dp[i].data() : nullptr;
  }
  Eigen::Vector3d p;
  if (!point_->Evaluate(parameters, p.data(), jacobians ? dp_ptr.data() : nullptr)) return false;
  if (!(p.z() > 1e-6)) return false;
  Eigen::Matrix<double, 2, 3> dq_dp;
  const Eigen::Vector2d q = lens_->Project(p, jacobians ? &dq_dp : nullptr, nullptr);
  Eigen::Map<Eigen::Vector2d> r(residuals);
  r = q - observed_px_;
  if (!jacobians) return true;
  for (std::size_t i = 0; i < blocks; ++i) {
    if (!jacobians[i]) continue;
    Eigen::Map<Eigen::Matrix<double, 2, kPoseBlockSize, Eigen::RowMajor>> J(jacobians[i]);
    J = dq_dp * dp[i];
  }
  return true;
}

std::unique_ptr<ceres::CostFunction> MakeDirectCornerCost(const LensModel* lens,
                                                          const Eigen::Vector3d& corner_board,
                                                          const Eigen::Vector2d& observed_px) {
  auto point = std::make_unique<ceres::AutoDiffCostFunction<DirectCornerPoint, 3, 6>>(
      new DirectCornerPoint{corner_board});
  return std::make_unique<ProjectedPointCost>(lens, observed_px, std::move(point), 1);
}

std::unique_ptr<ceres::CostFunction> MakeReflectedCornerCost(const LensModel* lens,
                                                             const Eigen::Vector3d& corner_board,
                                                             const MirrorSpec& mirror,
                                                             SlabModel slab,
                                                             const Eigen::Vector2d& observed_px) {
  auto point = std::make_unique<ceres::AutoDiffCostFunction<ReflectedCornerPoint, 3, 6, 6>>(
      new ReflectedCornerPoint{corner_board, mirror, slab});
  return std::make_unique<ProjectedPointCost>(lens, observed_px, std::move(point), 2);
}

}  // namespace calbench
