#include "libcal/chain/needle_protocols.h"

#include <Eigen/Dense>
#include <cmath>
#include <string>

namespace calbench::chain {
namespace {

std::string Deg(double rad) { return std::to_string(rad * 180 / M_PI).substr(0, 5) + " deg"; }

// RMS angle of unit axes about their mean direction.
double TiltRms(std::span<const Eigen::Vector3d> axes) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& d : axes) mean += d;
  mean.normalize();
  double ss = 0;
  for (const Eigen::Vector3d& d : axes) {
    const double a = std::atan2(d.cross(mean).norm(), d.dot(mean));
    ss += a * a;
  }
  return std::sqrt(ss / double(axes.size()));
}

}  // namespace

PivotResult EvaluatePivot(std::span<const RigidTransform> poses) {
  if (poses.size() < size_t(kMinPivotPoses))
    throw ChainInputError("too few poses for the pivot: " + std::to_string(poses.size()) +
                          "; the pivot least squares needs at least " + std::to_string(kMinPivotPoses) +
                          " poses of the needle rotated about its fixed tip");
  PivotResult r;
  std::vector<Eigen::Vector3d> axes;
  for (const RigidTransform& T : poses) axes.push_back(T.rotation().col(2));
  r.tilt_rms_rad = TiltRms(axes);
  // [R_i  -I] [tip; pivot] = -t_i, stacked.
  const int n = int(poses.size());
  Eigen::MatrixXd M(3 * n, 6);
  Eigen::VectorXd b(3 * n);
  for (int i = 0; i < n; ++i) {
    M.block<3, 3>(3 * i, 0) = poses[size_t(i)].rotation();
    M.block<3, 3>(3 * i, 3) = -Eigen::Matrix3d::Identity();
    b.segment<3>(3 * i) = -poses[size_t(i)].translation();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(M, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd s = svd.singularValues();
  // Rotations about one axis leave [a; R0 a] (a the axis) in M's null
  // space: the smallest singular value measures the missing rotation.
  if (s[5] < kMinPivotTiltRad * std::sqrt(double(n)) / 2 || r.tilt_rms_rad < kMinPivotTiltRad) {
    const Eigen::Vector3d axis = svd.matrixV().col(5).head<3>().normalized();
    throw ChainInputError(
        "poses without rotation diversity for the pivot: the needle rotates only about the axis (" +
        std::to_string(axis.x()).substr(0, 5) + ", " + std::to_string(axis.y()).substr(0, 5) + ", " +
        std::to_string(axis.z()).substr(0, 5) + ") of its frame (tilt RMS " + Deg(r.tilt_rms_rad) +
        "): the tip's offset along it is undetermined; tilt the needle about its fixed tip in "
        "two directions");
  }
  const Eigen::VectorXd x = svd.solve(b);
  r.tip_in_tool = x.head<3>();
  r.pivot_in_tracker = x.tail<3>();
  double ss = 0;
  for (const RigidTransform& T : poses) {
    const double d = (T * r.tip_in_tool - r.pivot_in_tracker).norm();
    r.residuals.push_back(d);
    ss += d * d;
  }
  r.rms = std::sqrt(ss / n);
  // The paper's: min sum_i |(I - d_i d_i^T)(p - a_i)|^2.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < poses.size(); ++i) {
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - axes[i] * axes[i].transpose();
    A += P;
    c += P * poses[i].translation();
  }
  r.line_pivot = A.ldlt().solve(c);
  ss = 0;
  for (size_t i = 0; i < poses.size(); ++i) {
    const Eigen::Vector3d v = r.line_pivot - poses[i].translation();
    const double d = (v - axes[i] * axes[i].dot(v)).norm();
    r.line_residuals.push_back(d);
    ss += d * d;
  }
  r.line_rms = std::sqrt(ss / n);
  return r;
}

StageStepsResult EvaluateStageSteps(std::span<const StageStepSample> samples) {
  if (samples.size() < 3)
    throw ChainInputError("too few points for the stage-steps test: " + std::to_string(samples.size()) +
                          "; step the needle through the image plane at least 3 times (the paper: 26)");
  StageStepsResult r;
  for (const StageStepSample& s : samples) {
    const Eigen::Vector3d d = s.needle_direction.normalized();
    if (std::abs(d.z()) < std::sin(2 * M_PI / 180))
      throw ChainInputError("sample " + std::to_string(s.index) +
                            ": the estimated needle axis is parallel to the image plane (within 2 deg): "
                            "it has no intersection point; tilt the needle through the plane");
    const Eigen::Vector3d p = s.needle_point - d * (s.needle_point.z() / d.z());
    r.estimated.push_back(p.head<2>());
    r.errors.push_back((p.head<2>() - s.segmented).norm());
  }
  r.error = Summarize(r.errors);
  return r;
}

GridResult EvaluateGrid(const RigidTransform& T_camera_plate, const GridLayout& layout,
                        std::span<const GridSample> samples) {
  if (samples.size() < 3)
    throw ChainInputError("too few holes for the grid test: " + std::to_string(samples.size()) +
                          "; place the tip in at least 3 holes (the paper: all 4 x 5)");
  GridResult r;
  std::vector<double> norms;
  for (const GridSample& s : samples) {
    if (s.row < 0 || s.row >= layout.rows || s.col < 0 || s.col >= layout.cols)
      throw ChainInputError("sample " + std::to_string(s.index) + ": hole (" + std::to_string(s.row) +
                            ", " + std::to_string(s.col) + ") is outside the " +
                            std::to_string(layout.rows) + " x " + std::to_string(layout.cols) + " grid");
    const Eigen::Vector3d hole = T_camera_plate * layout.hole(s.row, s.col);
    r.holes.push_back(hole);
    r.errors.push_back(s.tip - hole);
    norms.push_back(r.errors.back().norm());
  }
  r.error = Summarize(norms);
  return r;
}

}  // namespace calbench::chain
