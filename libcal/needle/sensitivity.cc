#include "libcal/needle/sensitivity.h"

#include <cmath>
#include <random>

#include "libcal/needle/needle_pose.h"

namespace calbench {

namespace {

double Radians(double deg) { return deg * M_PI / 180; }

// The needle's unit direction into the tissue (image frame).
Eigen::Vector3d InsertionDirection(const NeedleConfiguration& c) {
  const double t = Radians(c.tilt_deg);
  const Eigen::Vector3d in_plane(0, std::cos(t), -std::sin(t));
  return Eigen::AngleAxisd(Radians(c.yaw_deg), Eigen::Vector3d::UnitY()) * in_plane;
}

NeedleMarkings MarkingsOf(const SensitivityGeometry& g, int num_points) {
  return NeedleMarkings::Equal(num_points, g.spacing_mm, 0.0);
}

// Where the estimated needle line (camera frame) meets the image plane,
// through the calibration the tracker believes.
std::optional<Eigen::Vector3d> EstimatedTarget(const NeedlePose& pose, const RigidTransform& T_image_camera_believed) {
  return pose.Line().Transformed(T_image_camera_believed).IntersectZPlane();
}

void AddScenario(std::vector<SensitivityRow>* rows, const std::string& name, double value, SensitivityRow row) {
  row.scenario = name;
  row.value = value;
  rows->push_back(std::move(row));
}

}  // namespace

LensModel SensitivityPinholeCamera() {
  const LensModel paper = NeedlePaperCamera();
  return LensModel("LENSMODEL_PINHOLE", {paper.fx(), paper.fy(), paper.cx(), paper.cy()}, paper.imager());
}

NeedleTruth MakeNeedleTruth(const SensitivityGeometry& g, const NeedleConfiguration& c) {
  NeedleTruth truth;
  truth.target_image = Eigen::Vector3d(0, c.depth_mm, 0);
  const Eigen::Vector3d d = InsertionDirection(c);
  // The skin (y = 0) is crossed depth / d_y back along the needle.
  const double first = c.depth_mm / d.y() + g.first_edge_above_skin_mm;
  for (double offset : MarkingsOf(g, c.num_points).EdgeOffsets()) {
    truth.edges_image.push_back(truth.target_image - (first + offset) * d);
  }
  return truth;
}

RigidTransform SensitivityCameraPose(const SensitivityGeometry& g, const NeedleConfiguration& base) {
  const double a = Radians(g.camera_to_plane_deg);
  const Eigen::Vector3d z(0, std::cos(a), std::sin(a));  // down and away from the image plane
  // y along the image's lateral axis, so x (the image's long side) runs
  // along the needle's projection: the edges spread over the wide side.
  const Eigen::Vector3d y = Eigen::Vector3d::UnitX();
  Eigen::Matrix3d R;
  R << y.cross(z), y, z;
  const NeedleTruth truth = MakeNeedleTruth(g, base);
  const Eigen::Vector3d middle = 0.5 * (truth.edges_image.front() + truth.edges_image.back());
  return {R, middle - g.camera_distance_mm * z};
}

SensitivityRow EvaluateConfiguration(const LensModel& lens, const SensitivityGeometry& geometry,
                                     const RigidTransform& T_image_camera, const NeedleConfiguration& config,
                                     double sigma_px, const Eigen::Matrix3d& R_error, int trials,
                                     std::uint64_t seed) {
  const NeedleTruth truth = MakeNeedleTruth(geometry, config);
  const NeedleMarkings markings = MarkingsOf(geometry, config.num_points);
  const RigidTransform T_camera_image = T_image_camera.inverse();
  const RigidTransform believed = T_image_camera * RigidTransform(R_error, Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector2d> clean;
  for (const Eigen::Vector3d& p : truth.edges_image) clean.push_back(lens.Project(T_camera_image * p));

  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, sigma_px);
  SensitivityRow row;
  double sum = 0, sum_sq = 0;
  const int n = sigma_px > 0 ? trials : 1;
  for (int t = 0; t < n; ++t) {
    std::vector<Eigen::Vector2d> q = clean;
    if (sigma_px > 0) {
      for (Eigen::Vector2d& x : q) x += Eigen::Vector2d(noise(rng), noise(rng));
    }
    try {
      const std::optional<Eigen::Vector3d> target = EstimatedTarget(SolveNeedlePose(lens, q, markings), believed);
      if (!target) {
        ++row.failures;
        continue;
      }
      const double e = (*target - truth.target_image).norm();
      sum += e;
      sum_sq += e * e;
      ++row.trials;
    } catch (const NeedlePoseError&) {
      ++row.failures;
    }
  }
  if (row.trials > 0) {
    row.mean_error_mm = sum / row.trials;
    row.rms_error_mm = std::sqrt(sum_sq / row.trials);
  }
  return row;
}

std::vector<SensitivityRow> RunSensitivityStudy(const LensModel& lens, const SensitivityOptions& o) {
  const RigidTransform T_image_camera = SensitivityCameraPose(o.geometry, o.base);
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  std::vector<SensitivityRow> rows;
  // Each curve point draws from its own seed (o.seed, o.seed + 1, ... in
  // the order below), so the curves' noise is independent.
  std::uint64_t seed = o.seed;
  auto sweep = [&](const std::string& name, const auto& values, auto set) {
    for (const auto v : values) {
      NeedleConfiguration c = o.base;
      set(c, v);
      AddScenario(&rows, name, v,
                  EvaluateConfiguration(lens, o.geometry, T_image_camera, c, o.edge_sigma_px, I, o.trials, seed++));
    }
  };
  sweep("depth", o.depths_mm, [](NeedleConfiguration& c, double v) { c.depth_mm = v; });
  sweep("tilt", o.tilts_deg, [](NeedleConfiguration& c, double v) { c.tilt_deg = v; });
  sweep("yaw", o.yaws_deg, [](NeedleConfiguration& c, double v) { c.yaw_deg = v; });
  sweep("points", o.point_counts, [](NeedleConfiguration& c, int v) { c.num_points = v; });
  const char* axis_names[] = {"calibration-alpha", "calibration-beta", "calibration-gamma"};
  for (int axis = 0; axis < 3; ++axis) {
    const Eigen::Matrix3d R_error =
        Eigen::AngleAxisd(Radians(o.calibration_error_deg), Eigen::Vector3d::Unit(axis)).toRotationMatrix();
    for (double v : o.depths_mm) {
      NeedleConfiguration c = o.base;
      c.depth_mm = v;
      AddScenario(&rows, axis_names[axis], v,
                  EvaluateConfiguration(lens, o.geometry, T_image_camera, c, 0.0, R_error, 1, 0));
    }
  }
  return rows;
}

}  // namespace calbench
