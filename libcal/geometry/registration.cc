#include "libcal/geometry/registration.h"

#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>

namespace calbench {
namespace {

std::optional<Similarity> Umeyama(std::span<const Eigen::Vector3d> src,
                                  std::span<const Eigen::Vector3d> dst, bool with_scale) {
  if (src.size() != dst.size()) {
    throw std::invalid_argument("registration: point sets differ in size");
  }
  const std::size_t n = src.size();
  if (n < 3) return std::nullopt;
  Eigen::Vector3d mean_src = Eigen::Vector3d::Zero(), mean_dst = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    mean_src += src[i];
    mean_dst += dst[i];
  }
  mean_src /= double(n);
  mean_dst /= double(n);
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  double var_src = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = src[i] - mean_src;
    covariance += (dst[i] - mean_dst) * a.transpose();
    var_src += a.squaredNorm();
  }
  covariance /= double(n);
  var_src /= double(n);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(covariance, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Rank < 2 (all points on a line or a single point): rotation undefined.
  if (!(sv(1) > 1e-12 * std::max(1.0, sv(0)))) return std::nullopt;
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  const Eigen::Matrix3d R = svd.matrixU() * D * svd.matrixV().transpose();
  const double scale = with_scale ? (sv.asDiagonal() * D).trace() / var_src : 1.0;
  const Eigen::Vector3d t = mean_dst - scale * R * mean_src;
  return Similarity{scale, RigidTransform(R, t)};
}

}  // namespace

std::optional<RigidTransform> RegisterRigid(std::span<const Eigen::Vector3d> points_b,
                                            std::span<const Eigen::Vector3d> points_a) {
  auto s = Umeyama(points_b, points_a, false);
  if (!s) return std::nullopt;
  return s->T;
}

std::optional<Similarity> RegisterSimilarity(std::span<const Eigen::Vector3d> points_b,
                                             std::span<const Eigen::Vector3d> points_a) {
  return Umeyama(points_b, points_a, true);
}

double RegistrationRms(const RigidTransform& T_a_b, std::span<const Eigen::Vector3d> points_b,
                       std::span<const Eigen::Vector3d> points_a) {
  if (points_a.size() != points_b.size() || points_a.empty()) {
    throw std::invalid_argument("RegistrationRms: point sets empty or of different sizes");
  }
  double sum = 0;
  for (std::size_t i = 0; i < points_a.size(); ++i) {
    sum += (points_a[i] - T_a_b * points_b[i]).squaredNorm();
  }
  return std::sqrt(sum / double(points_a.size()));
}

}  // namespace calbench
