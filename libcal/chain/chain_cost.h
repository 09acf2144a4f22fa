// The Ceres cost functor of the joint robot-world/hand-eye solve
// (robot_chain.h), beside the chain error it implements.
//
// Parameter blocks, both zero at the stored estimate:
//   x = [omega_x (rad); v_x (mm)]: X = T_W_M = X0 Exp(x) to first order,
//       R_X = R_X0 Exp(omega_x), t_X = t_X0 + R_X0 v_x (a right twist);
//   z = [omega_z (rad); v_z (mm)]: Z = T_R_im = Exp(z) Z0 to first order,
//       R_Z = Exp(omega_z) R_Z0, t_Z = Exp(omega_z) t_Z0 + v_z (a left twist).
// The residual is E = (A X)^-1 Z B as [rotation vector; translation] in the
// marker frame, each component divided by its noise sigma.
#pragma once

#include <ceres/rotation.h>

#include <Eigen/Core>

#include "libcal/geometry/rigid_transform.h"

namespace calbench::chain {

struct ChainErrorCost {
  RigidTransform A, B, X0, Z0;                  // T_R_W(i), T_im_M(i), the stored X and Z
  Eigen::Matrix<double, 6, 1> inverse_sigma;    // 1 / sigma of [omega; t] of E

  template <typename T>
  bool operator()(const T* x, const T* z, T* residual) const {
    using M3 = Eigen::Matrix<T, 3, 3>;
    using V3 = Eigen::Matrix<T, 3, 1>;
    M3 exp_x, exp_z;
    ceres::AngleAxisToRotationMatrix(x, exp_x.data());  // column-major, Eigen's default
    ceres::AngleAxisToRotationMatrix(z, exp_z.data());
    const M3 R_A = A.rotation().cast<T>(), R_B = B.rotation().cast<T>();
    const M3 R_X0 = X0.rotation().cast<T>(), R_Z0 = Z0.rotation().cast<T>();
    const V3 v_x(x[3], x[4], x[5]), v_z(z[3], z[4], z[5]);
    // P = A X, Q = Z B, E = P^-1 Q.
    const M3 R_P = R_A * R_X0 * exp_x;
    const V3 t_P = R_A * (X0.translation().cast<T>() + R_X0 * v_x) + A.translation().cast<T>();
    const M3 R_Q = exp_z * R_Z0 * R_B;
    const V3 t_Q = exp_z * (R_Z0 * B.translation().cast<T>() + Z0.translation().cast<T>()) + v_z;
    const M3 R_E = R_P.transpose() * R_Q;
    const V3 t_E = R_P.transpose() * (t_Q - t_P);
    T omega[3];
    ceres::RotationMatrixToAngleAxis(R_E.data(), omega);
    for (int k = 0; k < 3; ++k) {
      residual[k] = omega[k] * inverse_sigma[k];
      residual[3 + k] = t_E[k] * inverse_sigma[3 + k];
    }
    return true;
  }
};

}  // namespace calbench::chain
