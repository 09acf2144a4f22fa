#include "libcal/needle/needle_pose.h"

#include <ceres/ceres.h>
#include <ceres/covariance.h>
#include <ceres/sphere_manifold.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "libcal/needle/pose_cost.h"

namespace calbench {

namespace {

void Fail(NeedlePoseFailure failure, const std::string& message) {
  throw NeedlePoseError(failure, std::string(ToString(failure)) + ": " + message);
}

void CheckInput(size_t num_points, const NeedleMarkings& markings) {
  if (num_points < 3) {
    Fail(NeedlePoseFailure::kTooFewPoints,
         std::to_string(num_points) + " marking edge point(s); the closed form needs at least 3");
  }
  if (markings.spacings_mm.size() + 1 != num_points) {
    Fail(NeedlePoseFailure::kSpacingMismatch, std::to_string(num_points) + " edge points need " +
                                                  std::to_string(num_points - 1) + " spacings, got " +
                                                  std::to_string(markings.spacings_mm.size()));
  }
  for (double d : markings.spacings_mm) {
    if (!(d > 0) || !std::isfinite(d)) {
      Fail(NeedlePoseFailure::kSpacingMismatch, "spacing " + std::to_string(d) + " mm is not positive");
    }
  }
}

double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// The unit normal of the plane through the camera centre that fits the
// rays best (eq. 7 for all pairs at once): the left singular vector of
// [V_1 .. V_p] with the smallest singular value.
Eigen::Vector3d RayPlaneNormal(std::span<const Eigen::Vector3d> rays) {
  Eigen::Matrix3Xd M(3, rays.size());
  for (size_t i = 0; i < rays.size(); ++i) M.col(i) = rays[i];
  const Eigen::JacobiSVD<Eigen::Matrix3Xd> svd(M, Eigen::ComputeFullU);
  return svd.matrixU().col(2);
}

void CheckGeometry(std::span<const Eigen::Vector3d> rays, const Eigen::Vector3d& n,
                   const NeedlePoseOptions& options) {
  double spread = 0;
  for (const Eigen::Vector3d& v : rays) spread = std::max(spread, AngleBetween(rays.front(), v));
  if (spread < options.min_ray_spread_rad) {
    Fail(NeedlePoseFailure::kAlongRay, "the marking edges' rays span " + std::to_string(spread) +
                                           " rad (< " + std::to_string(options.min_ray_spread_rad) +
                                           "): the needle points at the camera; tilt it or move the camera");
  }
  for (size_t i = 0; i < rays.size(); ++i) {
    const double off = std::asin(std::min(1.0, std::abs(n.dot(rays[i]))));
    if (off > options.max_off_plane_rad) {
      Fail(NeedlePoseFailure::kNotCollinear,
           "edge point " + std::to_string(i + 1) + " is " + std::to_string(off) +
               " rad off the plane of the others (limit " + std::to_string(options.max_off_plane_rad) +
               "): the points are not on one image line");
    }
  }
}

// C of eq. (16): for every pair of segments i < j, eq. (14) (alpha) and
// eq. (15) (beta). Accumulating into the columns gives eqs. (17)-(19)
// without their case distinction. Spacings are divided by their mean so
// that C's scale does not depend on the unit.
Eigen::MatrixXd BuildSystem(const std::vector<double>& alpha, const std::vector<double>& beta,
                            const std::vector<double>& spacings) {
  const int p = static_cast<int>(alpha.size());
  const double mean = std::accumulate(spacings.begin(), spacings.end(), 0.0) / spacings.size();
  const int q = (p - 1) * (p - 2);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(q, p);
  int r = 0;
  for (int i = 0; i + 1 < p; ++i) {
    for (int j = i + 1; j + 1 < p; ++j) {
      const double di = spacings[i] / mean, dj = spacings[j] / mean;
      for (const std::vector<double>* c : {&alpha, &beta}) {
        C(r, j + 1) += di * (*c)[j + 1];
        C(r, j) -= di * (*c)[j];
        C(r, i + 1) -= dj * (*c)[i + 1];
        C(r, i) += dj * (*c)[i];
        ++r;
      }
    }
  }
  return C;
}

// The scale k minimising sum (k L_i - d_i)^2, L_i = |s_{i+1} V_{i+1} - s_i V_i|:
// eq. (21) for every segment at once (the same k without noise).
double DistanceScale(const Eigen::VectorXd& S, std::span<const Eigen::Vector3d> rays,
                     const std::vector<double>& spacings) {
  double num = 0, den = 0;
  for (size_t i = 0; i + 1 < rays.size(); ++i) {
    const double L = (S[i + 1] * rays[i + 1] - S[i] * rays[i]).norm();
    num += spacings[i] * L;
    den += L * L;
  }
  return num / den;
}

// Points P_1 + c_i U of the line model.
std::vector<Eigen::Vector3d> LinePoints(const Eigen::Vector3d& P1, const Eigen::Vector3d& U,
                                        const std::vector<double>& offsets) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(offsets.size());
  for (double c : offsets) out.push_back(P1 + c * U);
  return out;
}

double ReprojectionRms(const LensModel& lens, std::span<const Eigen::Vector2d> q,
                       const std::vector<Eigen::Vector3d>& points) {
  double sum = 0;
  for (size_t i = 0; i < q.size(); ++i) sum += (lens.Project(points[i]) - q[i]).squaredNorm();
  return std::sqrt(sum / q.size());
}

}  // namespace

std::string_view ToString(NeedlePoseFailure failure) {
  switch (failure) {
    case NeedlePoseFailure::kTooFewPoints: return "too-few-points";
    case NeedlePoseFailure::kSpacingMismatch: return "spacing-mismatch";
    case NeedlePoseFailure::kUnprojectable: return "unprojectable";
    case NeedlePoseFailure::kNotCollinear: return "not-collinear";
    case NeedlePoseFailure::kAlongRay: return "along-ray";
    case NeedlePoseFailure::kDegenerateSystem: return "degenerate-system";
    case NeedlePoseFailure::kBehindCamera: return "behind-camera";
  }
  return "unknown";
}

NeedleMarkings NeedleMarkings::Equal(int num_points, double spacing_mm, double tip_to_first_edge_mm) {
  NeedleMarkings m;
  m.spacings_mm.assign(std::max(0, num_points - 1), spacing_mm);
  m.tip_to_first_edge_mm = tip_to_first_edge_mm;
  return m;
}

std::vector<double> NeedleMarkings::EdgeOffsets() const {
  std::vector<double> out{0.0};
  for (double d : spacings_mm) out.push_back(out.back() + d);
  return out;
}

std::optional<Eigen::Vector3d> NeedleLine::IntersectZPlane() const {
  if (std::abs(direction.z()) < 1e-12) return std::nullopt;
  return point - (point.z() / direction.z()) * direction;
}

NeedlePose SolveNeedlePoseFromRays(std::span<const Eigen::Vector3d> rays_in, const NeedleMarkings& markings,
                                   const NeedlePoseOptions& options) {
  CheckInput(rays_in.size(), markings);
  NeedlePose pose;
  for (const Eigen::Vector3d& v : rays_in) pose.rays.push_back(v.normalized());  // eq. (2)
  const std::vector<Eigen::Vector3d>& V = pose.rays;
  const Eigen::Vector3d n = RayPlaneNormal(V);
  CheckGeometry(V, n, options);

  // Eqs. (8)-(10): A = V_1 (in the fitted plane), B = n x A.
  const Eigen::Vector3d A = (V.front() - n.dot(V.front()) * n).normalized();
  const Eigen::Vector3d B = n.cross(A);
  std::vector<double> alpha, beta;
  for (const Eigen::Vector3d& v : V) {
    alpha.push_back(v.dot(A));
    beta.push_back(v.dot(B));
  }

  const Eigen::MatrixXd C = BuildSystem(alpha, beta, markings.spacings_mm);
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(C, Eigen::ComputeFullV);
  const Eigen::VectorXd& sv = svd.singularValues();
  const int p = static_cast<int>(V.size());
  if (sv.size() < p - 1 || !(sv[p - 2] > options.min_singular_ratio * sv[0])) {
    Fail(NeedlePoseFailure::kDegenerateSystem,
         "the depth equations C S = 0 have no unique solution (singular values " +
             std::to_string(sv[0]) + " .. " + std::to_string(sv[std::min<int>(p - 2, sv.size() - 1)]) +
             "); the needle lies along a ray or the spacings do not fit the points");
  }
  Eigen::VectorXd S = svd.matrixV().col(p - 1);
  if (S.sum() < 0) S = -S;
  if ((S.array() <= 0).any()) {
    Fail(NeedlePoseFailure::kBehindCamera,
         "the depths that fit the spacings put a marking behind the camera; check the point order and spacings");
  }
  S *= DistanceScale(S, V, markings.spacings_mm);  // eq. (21)

  for (int i = 0; i < p; ++i) pose.points_camera.push_back(S[i] * V[i]);  // eq. (3), F = 0
  pose.direction_camera = (pose.points_camera.back() - pose.points_camera.front()).normalized();
  pose.tip_camera = pose.points_camera.front() - markings.tip_to_first_edge_mm * pose.direction_camera;
  return pose;
}

NeedlePose SolveNeedlePose(const LensModel& lens, std::span<const Eigen::Vector2d> edge_points_px,
                           const NeedleMarkings& markings, const NeedlePoseOptions& options) {
  CheckInput(edge_points_px.size(), markings);
  std::vector<Eigen::Vector3d> rays;
  try {
    rays = lens.Unproject(edge_points_px);
  } catch (const std::exception& e) {
    Fail(NeedlePoseFailure::kUnprojectable, std::string("the lens model cannot unproject the edge points: ") + e.what());
  }
  for (size_t i = 0; i < rays.size(); ++i) {
    if (!rays[i].allFinite() || rays[i].z() <= 0) {
      Fail(NeedlePoseFailure::kUnprojectable, "edge point " + std::to_string(i + 1) + " (" +
                                                  std::to_string(edge_points_px[i].x()) + ", " +
                                                  std::to_string(edge_points_px[i].y()) +
                                                  ") px has no ray in front of the camera");
    }
  }
  NeedlePose pose = SolveNeedlePoseFromRays(rays, markings, options);
  pose.reprojection_rms_px = ReprojectionRms(
      lens, edge_points_px, LinePoints(pose.points_camera.front(), pose.direction_camera, markings.EdgeOffsets()));
  return pose;
}

NeedlePose RefineNeedlePose(const LensModel& lens, std::span<const Eigen::Vector2d> edge_points_px,
                            const NeedleMarkings& markings, const NeedlePose& initial,
                            const NeedleRefinementOptions& options) {
  CheckInput(edge_points_px.size(), markings);
  const std::vector<double> offsets = markings.EdgeOffsets();
  Eigen::Vector3d P1 = initial.points_camera.front();
  Eigen::Vector3d U = initial.direction_camera.normalized();

  ceres::Problem problem;
  for (size_t i = 0; i < edge_points_px.size(); ++i) {
    problem.AddResidualBlock(new NeedleEdgeReprojectionCost(&lens, edge_points_px[i], offsets[i]), nullptr,
                             P1.data(), U.data());
  }
  problem.SetManifold(U.data(), new ceres::SphereManifold<3>());
  ceres::Solver::Options so;
  so.max_num_iterations = options.max_iterations;
  so.linear_solver_type = ceres::DENSE_QR;
  so.logging_type = ceres::SILENT;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable()) {
    Fail(NeedlePoseFailure::kBehindCamera, "the reprojection refinement failed: " + summary.message);
  }

  NeedlePose pose = initial;
  pose.refined = true;
  U.normalize();
  const std::vector<Eigen::Vector3d> points = LinePoints(P1, U, offsets);
  pose.points_camera = points;
  pose.direction_camera = U;
  pose.tip_camera = P1 - markings.tip_to_first_edge_mm * U;
  pose.reprojection_rms_px = ReprojectionRms(lens, edge_points_px, points);
  for (size_t i = 0; i < points.size(); ++i) pose.rays[i] = points[i].normalized();

  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;  // the rank-deficient direction along U is expected
  ceres::Covariance covariance(co);
  const std::vector<std::pair<const double*, const double*>> blocks = {
      {P1.data(), P1.data()}, {P1.data(), U.data()}, {U.data(), U.data()}};
  if (covariance.Compute(blocks, &problem)) {
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> cpp, cpu, cuu;
    covariance.GetCovarianceBlock(P1.data(), P1.data(), cpp.data());
    covariance.GetCovarianceBlock(P1.data(), U.data(), cpu.data());
    covariance.GetCovarianceBlock(U.data(), U.data(), cuu.data());
    Matrix6d cov;
    cov << cpp, cpu, cpu.transpose(), cuu;
    const double var = options.edge_sigma_px * options.edge_sigma_px;  // residuals have unit weight
    pose.covariance = var * cov;
  }
  return pose;
}

NeedlePose NeedleAxisFromNearGenerator(const NeedlePose& surface_pose, double radius_mm) {
  if (!(radius_mm >= 0)) throw std::invalid_argument("needle radius must be >= 0 mm");
  NeedlePose axis = surface_pose;
  const Eigen::Vector3d& u = surface_pose.direction_camera;
  // From the generator towards the camera centre (the origin), across the needle.
  const Eigen::Vector3d to_camera = -surface_pose.points_camera.front();
  const Eigen::Vector3d across = to_camera - to_camera.dot(u) * u;
  if (radius_mm == 0 || across.norm() == 0) return axis;
  const Eigen::Vector3d shift = -radius_mm * across.normalized();
  for (Eigen::Vector3d& p : axis.points_camera) p += shift;
  axis.tip_camera += shift;
  return axis;
}

}  // namespace calbench
