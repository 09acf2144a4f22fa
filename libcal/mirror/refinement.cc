#include "libcal/mirror/refinement.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "libcal/mirror/cost_functions.h"

namespace calbench {
namespace {

using PoseBlock = std::array<double, kPoseBlockSize>;

PoseBlock ToBlock(const RigidTransform& T) {
  const Eigen::Vector3d r = T.rotation_vector();
  return {r.x(), r.y(), r.z(), T.translation().x(), T.translation().y(), T.translation().z()};
}

RigidTransform FromBlock(const PoseBlock& b) {
  return RigidTransform::FromRotationVector({b[0], b[1], b[2]}, {b[3], b[4], b[5]});
}

// Left Jacobian of SO(3): Exp(phi + e) ~= Exp(J_l(phi) e) Exp(phi). Maps the
// angle-axis covariance Ceres reports to the left-perturbation convention.
Eigen::Matrix3d LeftJacobianSO3(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  const Eigen::Matrix3d W = Hat(phi);
  if (theta < 1e-8) return Eigen::Matrix3d::Identity() + 0.5 * W;
  const double t2 = theta * theta;
  return Eigen::Matrix3d::Identity() + (1 - std::cos(theta)) / t2 * W +
         (theta - std::sin(theta)) / (t2 * theta) * W * W;
}

// The least-squares problem over a subset of the views (all but `omit`).
struct MirrorProblem {
  PoseBlock board;
  std::vector<PoseBlock> mirrors;  // per view (unused entry for `omit`)
  std::unique_ptr<ceres::LossFunction> loss;
  std::unique_ptr<ceres::Problem> problem;
  std::vector<ceres::ResidualBlockId> direct_ids, reflected_ids;
};

void AddView(const MirrorSetup& setup, const MirrorView& view, MirrorProblem* mp,
             PoseBlock* mirror) {
  const auto mirror_points = setup.mirror_board.ObjectPoints();
  const auto board_points = setup.transducer_board.ObjectPoints();
  for (std::size_t k = 0; k < mirror_points.size(); ++k) {
    auto cost = MakeDirectCornerCost(&setup.lens, mirror_points[k], view.mirror_board_px[k]);
    mp->direct_ids.push_back(
        mp->problem->AddResidualBlock(cost.release(), mp->loss.get(), mirror->data()));
  }
  for (std::size_t k = 0; k < board_points.size(); ++k) {
    auto cost = MakeReflectedCornerCost(&setup.lens, board_points[k], setup.mirror, setup.slab,
                                        view.transducer_board_px[k]);
    mp->reflected_ids.push_back(mp->problem->AddResidualBlock(
        cost.release(), mp->loss.get(), mp->board.data(), mirror->data()));
  }
}

std::unique_ptr<MirrorProblem> BuildProblem(const MirrorSetup& setup,
                                            std::span<const MirrorView> views,
                                            const RigidTransform& board_init,
                                            std::span<const RigidTransform> mirror_init,
                                            double huber_px, std::optional<std::size_t> omit) {
  auto mp = std::make_unique<MirrorProblem>();
  mp->board = ToBlock(board_init);
  for (const RigidTransform& T : mirror_init) mp->mirrors.push_back(ToBlock(T));
  mp->loss = std::make_unique<ceres::HuberLoss>(huber_px);
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  mp->problem = std::make_unique<ceres::Problem>(po);
  for (std::size_t i = 0; i < views.size(); ++i) {
    if (omit && *omit == i) continue;
    AddView(setup, views[i], mp.get(), &mp->mirrors[i]);
  }
  return mp;
}

ceres::Solver::Summary Solve(MirrorProblem* mp, int max_iterations) {
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_SCHUR;
  options.max_num_iterations = max_iterations;
  options.function_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, mp->problem.get(), &summary);
  return summary;
}

bool AllFinite(const PoseBlock& b) {
  return std::all_of(b.begin(), b.end(), [](double x) { return std::isfinite(x); });
}

// A solve whose summary says it failed (or whose parameters are not finite)
// is never used: absurd inputs (a mirror 1e18 mm thick) make Ceres fail,
// and its parameter blocks are then meaningless.
void RequireUsable(const ceres::Solver::Summary& summary, const MirrorProblem& mp,
                   const std::string& what) {
  const bool finite = AllFinite(mp.board) && std::all_of(mp.mirrors.begin(), mp.mirrors.end(), AllFinite);
  if (summary.IsSolutionUsable() && finite && std::isfinite(summary.final_cost)) return;
  throw std::runtime_error("mirror calibration: " + what + " failed (Ceres: " +
                           (finite ? summary.message : "non-finite parameters") +
                           "); check the mirror and board fixtures (thicknesses, sizes) and the "
                           "images");
}

// Residual statistics of a set of residual blocks (loss not applied).
ResidualStats Stats(ceres::Problem* problem, const std::vector<ceres::ResidualBlockId>& ids,
                    double* sum_squares) {
  ceres::Problem::EvaluateOptions eo;
  eo.residual_blocks = ids;
  eo.apply_loss_function = false;
  std::vector<double> r;
  problem->Evaluate(eo, nullptr, &r, nullptr, nullptr);
  ResidualStats s;
  s.count = int(ids.size());
  double sum = 0;
  for (std::size_t i = 0; i + 1 < r.size(); i += 2) {
    const double e2 = r[i] * r[i] + r[i + 1] * r[i + 1];
    sum += e2;
    s.max_px = std::max(s.max_px, std::sqrt(e2));
  }
  s.rms_px = s.count ? std::sqrt(sum / s.count) : 0;
  *sum_squares += sum;
  return s;
}

// True if every residual and Jacobian entry of the problem is finite: the
// covariance's SVD (Eigen) must never see a NaN or an infinity.
bool JacobianIsFinite(ceres::Problem* problem) {
  double cost = 0;
  std::vector<double> residuals;
  ceres::CRSMatrix jacobian;
  if (!problem->Evaluate(ceres::Problem::EvaluateOptions(), &cost, &residuals, nullptr, &jacobian)) {
    return false;
  }
  const auto finite = [](double x) { return std::isfinite(x); };
  return std::isfinite(cost) && std::all_of(residuals.begin(), residuals.end(), finite) &&
         std::all_of(jacobian.values.begin(), jacobian.values.end(), finite);
}

// Covariance of the board block in angle-axis (unit residual weights).
Matrix6d BoardCovariance(MirrorProblem* mp) {
  if (!JacobianIsFinite(mp->problem.get())) {
    throw std::runtime_error(
        "mirror calibration: the refined problem has non-finite residuals or derivatives; no "
        "covariance can be computed (check the mirror and board fixtures)");
  }
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = 0;
  ceres::Covariance covariance(co);
  const std::vector<std::pair<const double*, const double*>> blocks{
      {mp->board.data(), mp->board.data()}};
  if (!covariance.Compute(blocks, mp->problem.get())) {
    throw std::runtime_error(
        "mirror calibration: covariance is rank deficient (too few or degenerate mirror poses)");
  }
  Eigen::Matrix<double, 6, 6, Eigen::RowMajor> C;
  covariance.GetCovarianceBlock(mp->board.data(), mp->board.data(), C.data());
  if (!C.allFinite()) {
    throw std::runtime_error("mirror calibration: the covariance is not finite (degenerate mirror poses "
                             "or fixtures)");
  }
  return C;
}

Matrix6d ToLeftPerturbation(const Matrix6d& C_axis_angle, const PoseBlock& board) {
  Matrix6d A = Matrix6d::Identity();
  A.topLeftCorner<3, 3>() = LeftJacobianSO3({board[0], board[1], board[2]});
  return A * C_axis_angle * A.transpose();
}

Eigen::Matrix3d ProbeCovariance(const RigidTransform& T, const Matrix6d& C,
                                const Eigen::Vector3d& probe_camera) {
  // The board-fixed point at the probe: p = R p_b + t, so
  // dp = omega x (R p_b) + dt.
  const Eigen::Vector3d Rp = probe_camera - T.translation();
  Eigen::Matrix<double, 3, 6> A;
  A << -Hat(Rp), Eigen::Matrix3d::Identity();
  return A * C * A.transpose();
}

std::vector<LeaveOneOutChange> LeaveOneOut(const MirrorSetup& setup,
                                           std::span<const MirrorView> views,
                                           const MirrorCalibration& full,
                                           const RefinementOptions& options) {
  std::vector<LeaveOneOutChange> out;
  for (std::size_t i = 0; i < views.size(); ++i) {
    auto mp = BuildProblem(setup, views, full.T_camera_transducerboard, full.T_camera_mirrorboard,
                           options.huber_px, i);
    RequireUsable(Solve(mp.get(), options.max_iterations), *mp,
                  "the leave-one-out solve without " + views[i].name);
    out.push_back({views[i].name,
                   CompareTransforms(FromBlock(mp->board), full.T_camera_transducerboard)});
  }
  return out;
}

}  // namespace

Eigen::Vector3d MirrorCalibration::SigmaRotationRad() const {
  return covariance.diagonal().head<3>().cwiseSqrt();
}
Eigen::Vector3d MirrorCalibration::SigmaTranslationMm() const {
  return covariance.diagonal().tail<3>().cwiseSqrt();
}
double MirrorCalibration::ProbeSigmaMm() const { return std::sqrt(probe_covariance_mm2.trace()); }

MirrorCalibration RefineMirrorCalibration(const MirrorSetup& setup,
                                          std::span<const MirrorView> views,
                                          const RefinementOptions& options) {
  if (int(views.size()) < setup.min_images) {
    throw std::invalid_argument("mirror calibration needs at least " +
                                std::to_string(setup.min_images) + " usable images, got " +
                                std::to_string(views.size()));
  }
  std::vector<RigidTransform> mirror_init;
  for (const MirrorView& v : views) mirror_init.push_back(v.T_camera_mirrorboard);
  auto mp = BuildProblem(setup, views, CombineViews(views), mirror_init, options.huber_px,
                         std::nullopt);
  const ceres::Solver::Summary summary = Solve(mp.get(), options.max_iterations);
  RequireUsable(summary, *mp, "the joint refinement");

  MirrorCalibration out;
  out.T_camera_transducerboard = FromBlock(mp->board);
  for (const PoseBlock& b : mp->mirrors) out.T_camera_mirrorboard.push_back(FromBlock(b));
  double sum_squares = 0;
  out.direct = Stats(mp->problem.get(), mp->direct_ids, &sum_squares);
  out.reflected = Stats(mp->problem.get(), mp->reflected_ids, &sum_squares);
  const int residuals = 2 * (out.direct.count + out.reflected.count);
  const int parameters = kPoseBlockSize * int(1 + views.size());
  out.residual_sigma_px = std::sqrt(sum_squares / std::max(1, residuals - parameters));
  out.covariance = ToLeftPerturbation(BoardCovariance(mp.get()), mp->board) *
                   (out.residual_sigma_px * out.residual_sigma_px);
  out.probe_camera = options.probe_camera;
  out.probe_covariance_mm2 =
      ProbeCovariance(out.T_camera_transducerboard, out.covariance, options.probe_camera);
  out.iterations = int(summary.iterations.size());
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  if (options.leave_one_out) out.leave_one_out = LeaveOneOut(setup, views, out, options);
  return out;
}

Matrix6d ToLeftTwistCovariance(const Matrix6d& covariance_omega_dt, const Eigen::Vector3d& t) {
  Matrix6d A = Matrix6d::Identity();
  A.bottomLeftCorner<3, 3>() = Hat(t);
  return A * covariance_omega_dt * A.transpose();
}

Vector6d PoseError(const RigidTransform& estimate, const RigidTransform& truth) {
  Vector6d e;
  e << LogSO3(estimate.rotation() * truth.rotation().transpose()),
      estimate.translation() - truth.translation();
  return e;
}

double Mahalanobis2(const Vector6d& error, const Matrix6d& covariance) {
  return error.dot(covariance.ldlt().solve(error));
}

}  // namespace calbench
