#include "libcal/intrinsics/uncertainty.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "libcal/camera/opencv_api.h"
#include "libcal/geometry/registration.h"

namespace calbench {
namespace {

// d(R(r) p)/dr by central differences: the rotation-vector parametrisation
// mrcal's frames use; h = 1e-6 rad keeps the error ~1e-12 relative.
Eigen::Matrix3d RotatedPointJacobian(const Eigen::Vector3d& r, const Eigen::Vector3d& p) {
  Eigen::Matrix3d J;
  const double h = 1e-6;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d(k) = h;
    J.col(k) = (ExpSO3(r + d) * p - ExpSO3(r - d) * p) / (2 * h);
  }
  return J;
}

}  // namespace

Eigen::Matrix2d ProjectionCovariance(const IntrinsicsSolution& solution, const Eigen::Vector2d& q,
                                     const UncertaintyOptions& options) {
  const LensModel& model = solution.model;
  const int nintr = int(model.intrinsics().size());
  const int nframes = int(solution.T_camera_target.size());
  if (solution.state_covariance.rows() != nintr + 6 * nframes) {
    throw IntrinsicsError("this solution has no state covariance (OpenCV solver, or J'J singular: "
                          "some lens parameter is not determined by the corners)");
  }
  const bool at_infinity = options.distance_mm <= 0;
  const double w = at_infinity ? 0.0 : 1.0;  // translations matter at finite range only
  const Eigen::Vector3d v = model.Unproject(q);
  const Eigen::Vector3d p = at_infinity ? v : Eigen::Vector3d(v * options.distance_mm);

  Eigen::Matrix<double, 2, 3> dq_dp;
  Eigen::MatrixXd dq_dintr;
  model.Project(p, &dq_dp, &dq_dintr);
  const bool frames = options.method == UncertaintyMethod::kMeanFrames;
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(2, nintr + (frames ? 6 * nframes : 0));
  G.leftCols(nintr) = dq_dintr;
  if (frames) {
    for (int i = 0; i < nframes; ++i) {
      const RigidTransform& T = solution.T_camera_target[std::size_t(i)];
      const Eigen::Vector3d p_target = T.rotation().transpose() * (p - w * T.translation());
      Eigen::Matrix<double, 3, 6> dp;
      dp.leftCols<3>() = RotatedPointJacobian(T.rotation_vector(), p_target) / nframes;
      dp.rightCols<3>() = Eigen::Matrix3d::Identity() * (w / nframes);
      G.middleCols(nintr + 6 * i, 6) = dq_dp * dp;
    }
  }
  const Eigen::MatrixXd& S = solution.state_covariance;
  const Eigen::MatrixXd Ssub = frames ? S : Eigen::MatrixXd(S.topLeftCorner(nintr, nintr));
  return G * Ssub * G.transpose();
}

double WorstDirectionSigma(const Eigen::Matrix2d& covariance) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(covariance);
  return std::sqrt(std::max(0.0, es.eigenvalues()(1)));
}

std::vector<Eigen::Vector2d> ImagerGrid(ImagerSize imager, int cols, int rows) {
  std::vector<Eigen::Vector2d> out;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      out.emplace_back(c * (imager.width - 1.0) / std::max(1, cols - 1),
                       r * (imager.height - 1.0) / std::max(1, rows - 1));
  return out;
}

UncertaintyMap ComputeUncertaintyMap(const IntrinsicsSolution& solution, int cols, int rows,
                                     double threshold_px, const UncertaintyOptions& options) {
  UncertaintyMap m;
  m.cols = cols;
  m.rows = rows;
  const ImagerSize imager = solution.model.imager();
  m.pixels = ImagerGrid(imager, cols, rows);
  m.threshold_px = threshold_px > 0 ? threshold_px : solution.sigma_px;
  for (const auto& q : m.pixels) {
    const Eigen::Matrix2d c = ProjectionCovariance(solution, q, options);
    const double s = WorstDirectionSigma(c);
    m.sigma_px.push_back(s);
    m.rms_px.push_back(std::sqrt(std::max(0.0, c.trace())));
    m.valid.push_back(s < m.threshold_px ? 1 : 0);
  }
  const Eigen::Vector2d centre((imager.width - 1) / 2.0, (imager.height - 1) / 2.0);
  m.centre_sigma_px = WorstDirectionSigma(ProjectionCovariance(solution, centre, options));
  const double sx = (imager.width - 1.0) / std::max(1, cols - 1);
  const double sy = (imager.height - 1.0) / std::max(1, rows - 1);
  for (const auto& c : LargestRegionOutline(m.valid, cols, rows)) {
    m.valid_region_px.emplace_back(c.x() * sx, c.y() * sy);
  }
  return m;
}

ProjectionDiff CompareProjections(const LensModel& a, const LensModel& b, int cols, int rows,
                                  const std::vector<std::uint8_t>& mask, double distance_mm,
                                  bool fit_transform) {
  ProjectionDiff out;
  out.pixels = ImagerGrid(a.imager(), cols, rows);
  const double d = distance_mm > 0 ? distance_mm : 1e6;
  const std::vector<Eigen::Vector3d> va = a.Unproject(out.pixels);
  std::vector<Eigen::Vector3d> pa(va.size());
  for (std::size_t i = 0; i < va.size(); ++i) pa[i] = va[i] * d;
  auto in_mask = [&](std::size_t i) { return mask.empty() || mask[i]; };
  if (fit_transform) {
    const std::vector<Eigen::Vector3d> vb = b.Unproject(out.pixels);
    std::vector<Eigen::Vector3d> from, to;
    for (std::size_t i = 0; i < va.size(); ++i) {
      if (!in_mask(i)) continue;
      from.push_back(pa[i]);
      to.push_back(vb[i] * d);
    }
    if (auto T = RegisterRigid(from, to)) out.T_b_a = *T;
  }
  double sum = 0;
  int n = 0;
  for (std::size_t i = 0; i < pa.size(); ++i) {
    const double e = (b.Project(out.T_b_a * pa[i]) - out.pixels[i]).norm();
    out.diff_px.push_back(e);
    if (!in_mask(i)) continue;
    sum += e * e;
    ++n;
    out.max_px = std::max(out.max_px, e);
  }
  out.rms_px = n ? std::sqrt(sum / n) : 0.0;
  return out;
}

}  // namespace calbench
