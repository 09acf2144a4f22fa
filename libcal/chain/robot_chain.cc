#include "libcal/chain/robot_chain.h"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <sstream>

#include "libcal/camera/opencv_api.h"
#include "libcal/chain/chain_cost.h"
#include "libcal/chain/statistics.h"
#include "libcal/geometry/registration.h"

namespace calbench::chain {
namespace {

using Vector6 = Eigen::Matrix<double, 6, 1>;

std::vector<RobotChainSample> WithoutJumps(std::span<const RobotChainSample> samples,
                                           std::vector<int>* jumps) {
  std::vector<RobotChainSample> kept;
  for (const RobotChainSample& s : samples) {
    if (s.jump) {
      if (jumps) jumps->push_back(s.index);
    } else {
      kept.push_back(s);
    }
  }
  return kept;
}

void RequireSamples(size_t usable, size_t total) {
  if (usable < size_t(kMinChainSamples))
    throw ChainInputError("too few poses: " + std::to_string(usable) + " usable of " +
                          std::to_string(total) + " (jumps excluded); the chain evaluation needs at least " +
                          std::to_string(kMinChainSamples) + ": record more robot poses");
}

std::string Vec(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s.precision(2);
  s << std::fixed << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return s.str();
}

// E_i as [rotation vector; translation], marker frame.
Vector6 ChainResidual(const RobotChainSample& s, const RigidTransform& X, const RigidTransform& Z) {
  const RigidTransform E = (s.T_robot_wrist * X).inverse() * Z * s.T_image_marker;
  Vector6 r;
  r << E.rotation_vector(), E.translation();
  return r;
}

// The per-component noise of E under (X, Z): RMS of the components over
// the samples, floored so that a noiseless simulation stays well posed.
Vector6 ResidualSigma(std::span<const RobotChainSample> samples, const RigidTransform& X,
                      const RigidTransform& Z) {
  Vector6 ss = Vector6::Zero();
  for (const RobotChainSample& s : samples) ss += ChainResidual(s, X, Z).cwiseAbs2();
  Vector6 sigma = (ss / double(samples.size())).cwiseSqrt();
  for (int k = 0; k < 6; ++k) sigma[k] = std::max(sigma[k], k < 3 ? 1e-7 : 1e-5);
  return sigma;
}

// The same noise from the median absolute component (1.4826 x MAD about
// the fit's zero): the outlier test's scale. The RMS would let a few gross
// samples (a ridge combination one spacing off: a roll error of radians)
// inflate the scale they are tested against and pass (masking).
Vector6 RobustResidualSigma(std::span<const RobotChainSample> samples, const RigidTransform& X,
                            const RigidTransform& Z) {
  std::array<std::vector<double>, 6> components;
  for (const RobotChainSample& s : samples) {
    const Vector6 r = ChainResidual(s, X, Z);
    for (int k = 0; k < 6; ++k) components[std::size_t(k)].push_back(std::abs(r[k]));
  }
  Vector6 sigma;
  for (int k = 0; k < 6; ++k) {
    std::vector<double>& c = components[std::size_t(k)];
    std::nth_element(c.begin(), c.begin() + long(c.size() / 2), c.end());
    sigma[k] = std::max(1.4826 * c[c.size() / 2], k < 3 ? 1e-7 : 1e-5);
  }
  return sigma;
}

struct Refined {
  RigidTransform X, Z;
  Eigen::Matrix<double, 12, 12> covariance = Eigen::Matrix<double, 12, 12>::Zero();
  bool has_covariance = false;
};

// One Ceres refinement of (X, Z) from (X0, Z0) with fixed whitening sigma.
Refined Refine(std::span<const RobotChainSample> samples, const RigidTransform& X0,
               const RigidTransform& Z0, const Vector6& sigma, double huber, bool covariance) {
  double x[6] = {0, 0, 0, 0, 0, 0}, z[6] = {0, 0, 0, 0, 0, 0};
  ceres::Problem problem;
  for (const RobotChainSample& s : samples) {
    auto* cost = new ceres::AutoDiffCostFunction<ChainErrorCost, 6, 6, 6>(
        new ChainErrorCost{s.T_robot_wrist, s.T_image_marker, X0, Z0, sigma.cwiseInverse()});
    problem.AddResidualBlock(cost, huber > 0 ? new ceres::HuberLoss(huber) : nullptr, x, z);
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 100;
  options.function_tolerance = 1e-14;
  options.parameter_tolerance = 1e-14;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  const auto apply = [](const double* p, const RigidTransform& T0, bool right) {
    const Eigen::Matrix3d R = ExpSO3({p[0], p[1], p[2]});
    const Eigen::Vector3d v(p[3], p[4], p[5]);
    return right ? RigidTransform(T0.rotation() * R, T0.translation() + T0.rotation() * v)
                 : RigidTransform(R * T0.rotation(), R * T0.translation() + v);
  };
  Refined out{apply(x, X0, true), apply(z, Z0, false)};
  if (!covariance) return out;
  // The covariance at the optimum: the blocks re-centred on it (zero), so
  // that they are the twists of the stored transforms. Without the robust
  // loss: the inliers are what remains (outliers were removed before).
  ceres::Problem at_optimum;
  double x0[6] = {0, 0, 0, 0, 0, 0}, z0[6] = {0, 0, 0, 0, 0, 0};
  for (const RobotChainSample& s : samples)
    at_optimum.AddResidualBlock(new ceres::AutoDiffCostFunction<ChainErrorCost, 6, 6, 6>(
                                    new ChainErrorCost{s.T_robot_wrist, s.T_image_marker, out.X,
                                                       out.Z, sigma.cwiseInverse()}),
                                nullptr, x0, z0);
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  ceres::Covariance cov(co);
  const std::vector<std::pair<const double*, const double*>> blocks = {{x0, x0}, {z0, z0}, {x0, z0}};
  if (!cov.Compute(blocks, &at_optimum)) return out;
  Eigen::Matrix<double, 6, 6, Eigen::RowMajor> xx, zz, xz;
  cov.GetCovarianceBlock(x0, x0, xx.data());
  cov.GetCovarianceBlock(z0, z0, zz.data());
  cov.GetCovarianceBlock(x0, z0, xz.data());
  out.covariance << xx, xz, xz.transpose(), zz;
  out.has_covariance = true;
  return out;
}

// The jackknife's units: each pose once, the cycles of a repeated visit
// together (the tracker sees the same speckle there, so their errors
// repeat), in sample order; more than kMaxJackknifeGroups are merged into
// that many contiguous groups (a grouped jackknife: the cost stays bounded
// for a long log, and neighbouring poses, whose errors are alike, go
// together). Indices into samples.
constexpr size_t kMaxJackknifeGroups = 40;

std::vector<std::vector<size_t>> PoseUnits(std::span<const RobotChainSample> samples) {
  std::vector<std::vector<size_t>> units;
  std::map<int, size_t> unit_of_visit;
  for (size_t i = 0; i < samples.size(); ++i) {
    const int visit = samples[i].visit;
    if (visit < 0) {
      units.push_back({i});
      continue;
    }
    const auto [it, fresh] = unit_of_visit.emplace(visit, units.size());
    if (fresh) units.emplace_back();
    units[it->second].push_back(i);
  }
  if (units.size() <= kMaxJackknifeGroups) return units;
  std::vector<std::vector<size_t>> groups(kMaxJackknifeGroups);
  for (size_t u = 0; u < units.size(); ++u) {
    std::vector<size_t>& g = groups[u * kMaxJackknifeGroups / units.size()];
    g.insert(g.end(), units[u].begin(), units[u].end());
  }
  return groups;
}

// The least-squares fit on `samples` from (X, Z) with its noise estimate
// iterated toward its fixed point (the joint solve's final step).
Refined FitWithNoiseEstimate(std::span<const RobotChainSample> samples, Refined r, int passes, bool covariance) {
  for (int pass = 0; pass < passes; ++pass) {
    const Vector6 sigma = ResidualSigma(samples, r.X, r.Z);
    r = Refine(samples, r.X, r.Z, sigma, 0, covariance && pass == passes - 1);
  }
  return r;
}

double SquaredWhitened(const RobotChainSample& s, const RigidTransform& X, const RigidTransform& Z,
                       const Vector6& sigma) {
  return ChainResidual(s, X, Z).cwiseQuotient(sigma).squaredNorm();
}

}  // namespace

void CheckRotationDiversity(std::span<const RobotChainSample> samples) {
  // Relative wrist rotations, wrist frame of the first sample: their
  // rotation vectors' scatter says about which axes the wrist turned.
  if (samples.empty()) return;
  const Eigen::Matrix3d R0 = samples.front().T_robot_wrist.rotation();
  std::vector<Eigen::Matrix3d> relative;
  for (const RobotChainSample& s : samples) relative.push_back(R0.transpose() * s.T_robot_wrist.rotation());
  const Eigen::Matrix3d mean = AverageRotations(relative);
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Matrix3d& R : relative) {
    const Eigen::Vector3d w = LogSO3(mean.transpose() * R);
    scatter += w * w.transpose();
  }
  scatter /= double(samples.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);  // ascending
  const Eigen::Vector3d spread = eig.eigenvalues().cwiseMax(0).cwiseSqrt();
  if (spread[2] < kMinRotationSpreadRad)
    throw ChainInputError(
        "poses without rotation diversity: the wrist hardly rotates between the poses (RMS " +
        std::to_string(spread[2] * 180 / M_PI) +
        " deg): AX = ZB is degenerate; record poses that tilt the wrist by 10 deg or more about "
        "two different axes");
  if (spread[1] < kMinRotationSpreadRad)
    throw ChainInputError(
        "poses without rotation diversity: the wrist rotates only about the axis " +
        Vec(eig.eigenvectors().col(2)) + " (wrist frame, RMS " + std::to_string(spread[2] * 180 / M_PI) +
        " deg); the rotation about a second axis, e.g. " + Vec(eig.eigenvectors().col(1)) +
        ", is missing (RMS " + std::to_string(spread[1] * 180 / M_PI) +
        " deg): AX = ZB is degenerate (the mount's offset along that axis is undetermined); "
        "add poses that tilt the wrist about it");
}

ChainSolution SolveTwoStep(std::span<const RobotChainSample> samples,
                           const RigidTransform& T_wrist_marker_nominal) {
  ChainSolution sol;
  sol.method = "two-step (paper)";
  const std::vector<RobotChainSample> used = WithoutJumps(samples, &sol.excluded_jumps);
  RequireSamples(used.size(), samples.size());
  // Step 1: register tracked marker origins (image) to the robot's (base).
  std::vector<Eigen::Vector3d> p_image, p_robot;
  for (const RobotChainSample& s : used) {
    p_image.push_back(s.T_image_marker.translation());
    p_robot.push_back((s.T_robot_wrist * T_wrist_marker_nominal).translation());
    sol.used.push_back(s.index);
  }
  const std::optional<RigidTransform> T_robot_image = RegisterRigid(p_image, p_robot);
  if (!T_robot_image)
    throw ChainInputError(
        "the marker positions are collinear: the registration of tracked to robot positions is "
        "degenerate; move the robot through a trajectory that spans an area or a volume");
  sol.T_robot_image = *T_robot_image;
  // Step 2: the marker's roll about its shaft axis z_M so that theta has
  // zero mean. A roll about M's origin moves no marker position, so step 1
  // stands; theta of E moves by minus the roll (exactly, up to the coupling
  // with phi and psi, which the iteration removes).
  sol.T_wrist_marker = T_wrist_marker_nominal;
  for (int it = 0; it < 20; ++it) {
    double mean_theta = 0;
    for (const SampleError& e : ChainErrors(used, sol)) mean_theta += e.theta / double(used.size());
    sol.T_wrist_marker = sol.T_wrist_marker * RigidTransform(ExpSO3({0, 0, mean_theta}), Eigen::Vector3d::Zero());
    if (std::abs(mean_theta) < 1e-13) break;
  }
  return sol;
}

namespace {

// The joint solve's estimate (no covariance) on samples without jumps:
// the OpenCV seed, robust passes, the outlier test, the least-squares fit.
struct JointEstimate {
  Refined fit;
  std::vector<RobotChainSample> inliers;
  std::vector<int> rejected;
};

JointEstimate EstimateJoint(std::span<const RobotChainSample> used, size_t total, const JointSolveOptions& options,
                            bool gauss_newton_covariance) {
  RequireSamples(used.size(), total);
  CheckRotationDiversity(used);
  std::vector<RigidTransform> A, B;
  for (const RobotChainSample& s : used) A.push_back(s.T_robot_wrist), B.push_back(s.T_image_marker);
  RobotWorldHandEye seed;
  try {
    seed = CalibrateRobotWorldHandEyeOpenCv(A, B, RobotWorldHandEyeMethod::kShah);
  } catch (const OpenCvError& e) {
    throw ChainInputError(std::string("the AX = ZB seed failed: ") + e.what());
  }
  // Whitening from the seed's residuals, a robust fit, then the noise
  // re-estimated from the fit and the fit repeated.
  RigidTransform X = seed.X, Z = seed.Z;
  Vector6 sigma = ResidualSigma(used, X, Z);
  for (int pass = 0; pass < 2; ++pass) {
    const Refined r = Refine(used, X, Z, sigma, options.huber, false);
    X = r.X, Z = r.Z;
    sigma = RobustResidualSigma(used, X, Z);
  }
  // Outliers: rejected by index, then the fit repeated on the rest.
  JointEstimate out;
  for (const RobotChainSample& s : used) {
    if (SquaredWhitened(s, X, Z, sigma) > options.outlier_chi2)
      out.rejected.push_back(s.index);
    else
      out.inliers.push_back(s);
  }
  RequireSamples(out.inliers.size(), total);
  // The least-squares fit on the inliers with its noise estimate iterated
  // to their fixed point (so the result does not depend on the path).
  out.fit = FitWithNoiseEstimate(out.inliers, Refined{X, Z}, 4, gauss_newton_covariance);
  return out;
}

// Delete-one-pose jackknife covariance of [right twist of X; left twist of
// Z] about the full estimate: (g - 1) / g * sum (d_u - mean)(d_u - mean)^T
// over the g estimates without pose u, each the whole estimator (seed,
// robust passes, outlier test, fit), so that its outlier decisions vary
// too. Empty when a subset is degenerate (the poses are too few to spare
// one: the Gauss-Newton covariance is then what there is).
std::optional<Eigen::Matrix<double, 12, 12>> JackknifeCovariance(std::span<const RobotChainSample> used,
                                                                 const std::vector<std::vector<size_t>>& units,
                                                                 const Refined& full, const JointSolveOptions& options) {
  std::vector<Eigen::Matrix<double, 12, 1>> d;
  for (const std::vector<size_t>& unit : units) {
    std::vector<RobotChainSample> rest;
    for (size_t i = 0; i < used.size(); ++i)
      if (std::find(unit.begin(), unit.end(), i) == unit.end()) rest.push_back(used[i]);
    try {
      const Refined r = EstimateJoint(rest, rest.size(), options, false).fit;
      Eigen::Matrix<double, 12, 1> di;
      di << (full.X.inverse() * r.X).Log(), (r.Z * full.Z.inverse()).Log();
      d.push_back(di);
    } catch (const ChainInputError&) {
      return std::nullopt;
    }
  }
  const double g = double(d.size());
  Eigen::Matrix<double, 12, 1> mean = Eigen::Matrix<double, 12, 1>::Zero();
  for (const auto& di : d) mean += di / g;
  Eigen::Matrix<double, 12, 12> cov = Eigen::Matrix<double, 12, 12>::Zero();
  for (const auto& di : d) cov += (di - mean) * (di - mean).transpose();
  return cov * ((g - 1) / g);
}

}  // namespace

ChainSolution SolveJoint(std::span<const RobotChainSample> samples, const JointSolveOptions& options) {
  ChainSolution sol;
  sol.method = "joint AX=ZB";
  const std::vector<RobotChainSample> used = WithoutJumps(samples, &sol.excluded_jumps);
  const std::vector<std::vector<size_t>> units = PoseUnits(used);
  const bool jackknife = options.covariance && options.jackknife && units.size() >= size_t(kMinJackknifePoses);
  JointEstimate e = EstimateJoint(used, samples.size(), options, options.covariance);
  Refined& r = e.fit;
  sol.T_wrist_marker = r.X;
  sol.T_robot_image = r.Z;
  sol.residual_sigma = ResidualSigma(e.inliers, r.X, r.Z);
  sol.rejected_outliers = e.rejected;
  for (const RobotChainSample& s : e.inliers) sol.used.push_back(s.index);
  sol.covariance_units = int(units.size());
  if (r.has_covariance) sol.covariance_method = "gauss-newton";
  if (jackknife) {
    if (const auto cov = JackknifeCovariance(used, units, r, options)) {
      r.covariance = *cov;
      r.has_covariance = true;
      sol.covariance_method = "jackknife";
    }
  }
  if (r.has_covariance) {
    sol.cov_wrist_marker = TransformCovariance{r.covariance.topLeftCorner<6, 6>(), PerturbationSide::kRight};
    sol.cov_robot_image = TransformCovariance{r.covariance.bottomRightCorner<6, 6>(), PerturbationSide::kLeft};
  }
  return sol;
}

double ThreeSigmaSquaredMahalanobis(const ChainSolution& solution) {
  return solution.covariance_method == "jackknife"
             ? HotellingT2Quantile(6, solution.covariance_units, kThreeSigmaProbability)
             : ChiSquareQuantile(6, kThreeSigmaProbability);
}

ConstantOffsets SplitConstantOffsets(std::span<const Eigen::Vector3d> errors_image,
                                     std::span<const Eigen::Matrix3d> R_image_marker) {
  if (errors_image.size() != R_image_marker.size())
    throw std::invalid_argument("SplitConstantOffsets: one rotation per error");
  ConstantOffsets out;
  out.rest.assign(errors_image.begin(), errors_image.end());
  if (out.rest.empty()) return out;
  Eigen::MatrixXd A(3 * out.rest.size(), 6);
  Eigen::VectorXd b(3 * out.rest.size());
  for (size_t i = 0; i < out.rest.size(); ++i) {
    A.block<3, 3>(3 * long(i), 0).setIdentity();
    A.block<3, 3>(3 * long(i), 3) = R_image_marker[i];
    b.segment<3>(3 * long(i)) = out.rest[i];
  }
  const Eigen::VectorXd c = A.colPivHouseholderQr().solve(b);
  out.image = c.head<3>();
  out.marker = c.tail<3>();
  for (size_t i = 0; i < out.rest.size(); ++i) out.rest[i] -= out.image + R_image_marker[i] * out.marker;
  return out;
}

std::vector<SampleError> ChainErrors(std::span<const RobotChainSample> samples,
                                     const ChainSolution& solution, bool include_jumps) {
  std::vector<SampleError> out;
  const RigidTransform T_image_robot = solution.T_robot_image.inverse();
  for (const RobotChainSample& s : samples) {
    if (s.jump && !include_jumps) continue;
    const RigidTransform T_robot_marker = s.T_robot_wrist * solution.T_wrist_marker;
    const RigidTransform E = T_robot_marker.inverse() * solution.T_robot_image * s.T_image_marker;
    const Eigen::Vector3d w = E.rotation_vector();
    SampleError e;
    e.index = s.index;
    e.position = s.T_image_marker.translation() - T_image_robot * T_robot_marker.translation();
    e.theta = w.z();
    e.phi = w.x();
    e.psi = w.y();
    out.push_back(e);
  }
  return out;
}

ChainTable TabulateChainErrors(std::span<const SampleError> errors) {
  ChainTable t;
  t.count = int(errors.size());
  if (errors.empty()) return t;
  std::vector<double> norm, x, y, z, theta, phi, psi, angle;
  for (const SampleError& e : errors) {
    norm.push_back(e.position.norm());
    x.push_back(e.position.x()), y.push_back(e.position.y()), z.push_back(e.position.z());
    theta.push_back(e.theta), phi.push_back(e.phi), psi.push_back(e.psi);
    angle.push_back(Eigen::Vector3d(e.theta, e.phi, e.psi).norm());
  }
  const Summary n = Summarize(norm), a = Summarize(angle);
  t.mean_position_error = n.mean;
  t.rms_position_error = n.rms;
  t.max_position_error = n.max;
  t.p95_position_error = n.p95;
  t.rms_angle_error = a.rms;
  t.max_angle_error = a.max;
  t.mean_position = {Mean(x), Mean(y), Mean(z)};
  t.std_position = {SampleStd(x), SampleStd(y), SampleStd(z)};
  t.mean_theta = Mean(theta), t.mean_phi = Mean(phi), t.mean_psi = Mean(psi);
  t.std_theta = SampleStd(theta), t.std_phi = SampleStd(phi), t.std_psi = SampleStd(psi);
  return t;
}

CrossValidation CrossValidateJoint(std::span<const RobotChainSample> samples, int folds) {
  const std::vector<RobotChainSample> used = WithoutJumps(samples, nullptr);
  const size_t largest_fold = folds > 0 ? (used.size() + size_t(folds) - 1) / size_t(folds) : 0;
  if (folds < 2 || used.size() < size_t(folds) || used.size() - largest_fold < size_t(kMinChainSamples))
    throw ChainInputError("too few poses for " + std::to_string(folds) + "-fold validation: " +
                          std::to_string(used.size()) + " usable; give fewer folds or more poses");
  CrossValidation cv;
  cv.folds = folds;
  double ss_p = 0, ss_a = 0;
  int n = 0;
  for (int f = 0; f < folds; ++f) {
    std::vector<RobotChainSample> train, test;
    for (size_t i = 0; i < used.size(); ++i) (int(i % size_t(folds)) == f ? test : train).push_back(used[i]);
    JointSolveOptions o;
    o.covariance = false;
    const ChainSolution sol = SolveJoint(train, o);
    FoldResult r{f, int(train.size()), int(test.size()), 0, 0};
    for (const SampleError& e : ChainErrors(test, sol)) {
      const double p2 = e.position.squaredNorm(), a2 = Eigen::Vector3d(e.theta, e.phi, e.psi).squaredNorm();
      r.rms_position_error += p2, r.rms_angle_error += a2;
      ss_p += p2, ss_a += a2, ++n;
    }
    r.rms_position_error = std::sqrt(r.rms_position_error / double(test.size()));
    r.rms_angle_error = std::sqrt(r.rms_angle_error / double(test.size()));
    cv.results.push_back(r);
  }
  cv.rms_position_error = std::sqrt(ss_p / n);
  cv.rms_angle_error = std::sqrt(ss_a / n);
  return cv;
}

std::vector<PoseFigures> EvaluateIso9283(std::span<const RobotChainSample> samples,
                                         const ChainSolution& solution) {
  std::map<int, std::vector<const RobotChainSample*>> visits;
  for (const RobotChainSample& s : samples)
    if (s.visit >= 0 && !s.jump) visits[s.visit].push_back(&s);
  std::vector<PoseFigures> out;
  for (const auto& [visit, list] : visits) {
    if (list.size() < 2) continue;
    std::vector<RigidTransform> commanded, attained;
    for (const RobotChainSample* s : list) {
      commanded.push_back(s->T_robot_wrist * solution.T_wrist_marker);
      attained.push_back(solution.T_robot_image * s->T_image_marker);
    }
    const RigidTransform c = AverageTransforms(commanded);
    PoseFigures f;
    f.visit = visit;
    f.cycles = int(list.size());
    Eigen::Vector3d mean_p = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> abc;
    for (const RigidTransform& a : attained) {
      mean_p += a.translation() / double(attained.size());
      abc.push_back(LogSO3(c.rotation().transpose() * a.rotation()));
    }
    f.AP_xyz = mean_p - c.translation();
    f.AP_p = f.AP_xyz.norm();
    std::vector<double> l;
    for (const RigidTransform& a : attained) l.push_back((a.translation() - mean_p).norm());
    f.RP_l = Mean(l) + 3 * SampleStd(l);
    for (int k = 0; k < 3; ++k) {
      std::vector<double> comp;
      for (const Eigen::Vector3d& d : abc) comp.push_back(d[k]);
      f.AP_abc[k] = std::abs(Mean(comp));
      f.RP_abc[k] = 3 * SampleStd(comp);
    }
    out.push_back(f);
  }
  return out;
}

Eigen::Vector3d RelativeAngles(const Eigen::Matrix3d& R_ref, const Eigen::Matrix3d& R) {
  const Eigen::Vector3d w = LogSO3(R_ref.transpose() * R);
  return {w.z(), w.x(), w.y()};
}

}  // namespace calbench::chain
