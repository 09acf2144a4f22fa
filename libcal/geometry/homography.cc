#include "libcal/geometry/homography.h"

#include <Eigen/SVD>
#include <cmath>

namespace calbench {
namespace {

// Hartley normalisation: centroid to the origin, mean distance sqrt(2).
Eigen::Matrix3d Normaliser(std::span<const Eigen::Vector2d> pts) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= double(pts.size());
  double d = 0;
  for (const auto& p : pts) d += (p - mean).norm();
  d /= double(pts.size());
  const double s = d > 0 ? std::sqrt(2.0) / d : 1.0;
  Eigen::Matrix3d T;
  T << s, 0, -s * mean.x(), 0, s, -s * mean.y(), 0, 0, 1;
  return T;
}

}  // namespace

std::optional<Eigen::Matrix3d> FitHomography(std::span<const Eigen::Vector2d> plane,
                                             std::span<const Eigen::Vector2d> pixels) {
  const std::size_t n = plane.size();
  if (n < 4 || pixels.size() != n) return std::nullopt;
  const Eigen::Matrix3d Ta = Normaliser(plane), Tb = Normaliser(pixels);
  Eigen::MatrixXd A(2 * n, 9);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = Ta * plane[i].homogeneous();
    const Eigen::Vector3d b = Tb * pixels[i].homogeneous();
    const auto r = Eigen::Index(2 * i);
    A.row(r) << 0, 0, 0, -a.transpose(), b.y() * a.transpose();
    A.row(r + 1) << a.transpose(), 0, 0, 0, -b.x() * a.transpose();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const auto& sv = svd.singularValues();
  if (sv(7) < 1e-9 * sv(0)) return std::nullopt;  // rank < 8: collinear points
  const Eigen::VectorXd h = svd.matrixV().col(8);
  Eigen::Matrix3d H;
  H << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  H = Tb.inverse() * H * Ta;
  return H / H.norm();
}

}  // namespace calbench
