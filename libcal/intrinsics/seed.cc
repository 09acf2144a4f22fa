#include "libcal/intrinsics/seed.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "libcal/camera/opencv_api.h"
#include "libcal/geometry/homography.h"

namespace calbench {
std::optional<double> FocalFromHomographies(std::span<const Eigen::Matrix3d> homographies,
                                            ImagerSize imager) {
  const double cx = (imager.width - 1) / 2.0, cy = (imager.height - 1) / 2.0;
  Eigen::Matrix3d C;
  C << 1, 0, -cx, 0, 1, -cy, 0, 0, 1;
  // With K = diag(f, f, 1) after shifting the centre, the image of the
  // absolute conic is diag(a, a, 1), a = 1/f^2. Each homography gives
  // h1' w h2 = 0 and h1' w h1 = h2' w h2, both linear in a.
  std::vector<double> A, b;
  for (const Eigen::Matrix3d& H0 : homographies) {
    const Eigen::Matrix3d H = C * H0;
    // Scale-free: both constraints are homogeneous in H.
    const double s = 1.0 / std::max(H.col(0).norm(), 1e-300);
    const Eigen::Vector3d g1 = H.col(0) * s, g2 = H.col(1) * s;
    A.push_back(g1.x() * g2.x() + g1.y() * g2.y());
    b.push_back(-g1.z() * g2.z());
    A.push_back(g1.x() * g1.x() + g1.y() * g1.y() - g2.x() * g2.x() - g2.y() * g2.y());
    b.push_back(-(g1.z() * g1.z() - g2.z() * g2.z()));
  }
  double ata = 0, atb = 0;
  for (std::size_t i = 0; i < A.size(); ++i) {
    ata += A[i] * A[i];
    atb += A[i] * b[i];
  }
  if (!(ata > 0)) return std::nullopt;
  const double a = atb / ata;
  if (!(a > 0)) return std::nullopt;
  const double f = 1.0 / std::sqrt(a);
  // A focal length beyond 100x the imager means the constraints were all
  // noise (near-parallel views).
  if (!(f < 100.0 * std::max(imager.width, imager.height))) return std::nullopt;
  return f;
}

double SeedFocal(const IntrinsicsProblem& problem, std::span<const int> views,
                 const IntrinsicsOptions& options) {
  if (options.focal_seed_px > 0) return options.focal_seed_px;
  std::vector<Eigen::Matrix3d> Hs;
  for (int v : views) {
    const BoardDetection& d = problem.views[std::size_t(v)].detection;
    std::vector<Eigen::Vector2d> plane, pixels;
    for (std::size_t i = 0; i < d.pixels.size(); ++i) {
      if (!d.IsValid(i)) continue;
      plane.push_back(problem.target.points[i].head<2>());
      pixels.push_back(d.pixels[i]);
    }
    if (auto H = FitHomography(plane, pixels)) Hs.push_back(*H);
  }
  const auto f = FocalFromHomographies(Hs, problem.imager);
  if (!f) {
    throw IntrinsicsError(
        "the focal length is unobservable from these views (they are all nearly parallel to "
        "each other or to the image plane): tilt the target by 20-40 degrees in different "
        "directions, or give a focal-length seed");
  }
  return *f;
}

std::vector<RigidTransform> SeedPoses(const IntrinsicsProblem& problem, std::span<const int> views,
                                      const LensModel& seed_model) {
  std::vector<RigidTransform> out;
  for (int v : views) {
    const IntrinsicsView& view = problem.views[std::size_t(v)];
    std::vector<Eigen::Vector3d> obj;
    std::vector<Eigen::Vector2d> pix;
    for (std::size_t i = 0; i < view.detection.pixels.size(); ++i) {
      if (!view.detection.IsValid(i)) continue;
      obj.push_back(problem.target.points[i]);
      pix.push_back(view.detection.pixels[i]);
    }
    std::vector<Eigen::Vector2d> normalized;
    for (const Eigen::Vector3d& ray : seed_model.Unproject(pix)) {
      normalized.push_back(ray.head<2>() / ray.z());
    }
    auto T = SolvePnPNormalized(obj, normalized);
    if (!T || T->translation().z() <= 0) {
      throw IntrinsicsError("view " + view.name + ": cannot estimate the target's pose (PnP " +
                            "failed); check the target geometry or drop the view");
    }
    out.push_back(*T);
  }
  return out;
}

double TiltSpreadDeg(std::span<const RigidTransform> T_camera_target) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> normals;
  for (const auto& T : T_camera_target) {
    Eigen::Vector3d n = T.rotation().col(2);
    if (n.z() > 0) n = -n;  // the side facing the camera
    normals.push_back(n);
    mean += n;
  }
  if (normals.empty() || mean.norm() == 0) return 0;
  mean.normalize();
  double worst = 0;
  for (const auto& n : normals) worst = std::max(worst, std::acos(std::clamp(n.dot(mean), -1.0, 1.0)));
  return worst * 180.0 / M_PI;
}

}  // namespace calbench
