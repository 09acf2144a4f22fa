// Ceres cost function of the needle-pose refinement, beside its math: the
// pixel residual of one marking edge, the line point P_1 + c U projected
// through mrcal (analytic dq/dp, not templated) minus the extracted Q.
//
//   r = project(P_1 + c U) - Q,   dr/dP_1 = dq/dp,   dr/dU = c dq/dp.
#pragma once

#include <ceres/sized_cost_function.h>

#include <Eigen/Core>

#include "libcal/camera/lens_model.h"

namespace calbench {

class NeedleEdgeReprojectionCost : public ceres::SizedCostFunction<2, 3, 3> {
 public:
  // offset_mm: c, the edge's distance from the first edge along the needle.
  NeedleEdgeReprojectionCost(const LensModel* lens, Eigen::Vector2d observed_px, double offset_mm)
      : lens_(lens), observed_(std::move(observed_px)), offset_(offset_mm) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const Eigen::Map<const Eigen::Vector3d> P1(parameters[0]);
    const Eigen::Map<const Eigen::Vector3d> U(parameters[1]);
    const Eigen::Vector3d p = P1 + offset_ * U;
    if (!(p.z() > 0)) return false;  // behind the camera: Ceres takes a shorter step
    Eigen::Matrix<double, 2, 3> dq_dp;
    const Eigen::Vector2d q = lens_->Project(p, &dq_dp, nullptr);
    Eigen::Map<Eigen::Vector2d> r(residuals);
    r = q - observed_;
    using Jacobian = Eigen::Matrix<double, 2, 3, Eigen::RowMajor>;
    if (jacobians != nullptr && jacobians[0] != nullptr) {
      Eigen::Map<Jacobian> dr_dP1(jacobians[0]);
      dr_dP1 = dq_dp;
    }
    if (jacobians != nullptr && jacobians[1] != nullptr) {
      Eigen::Map<Jacobian> dr_dU(jacobians[1]);
      dr_dU = offset_ * dq_dp;
    }
    return true;
  }

 private:
  const LensModel* lens_;
  Eigen::Vector2d observed_;
  double offset_;
};

}  // namespace calbench
