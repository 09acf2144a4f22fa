#include "libcal/needle/sensitivity.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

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

// The edges of a needle through `target` along direction d (into the tissue).
NeedleTruth EdgesFrom(const SensitivityGeometry& g, const Eigen::Vector3d& target, const Eigen::Vector3d& d,
                      int num_points) {
  NeedleTruth truth;
  truth.target_image = target;
  // The skin (y = 0) is crossed target.y / d_y back along the needle.
  truth.target_to_first_edge_mm = target.y() / d.y() + g.first_edge_above_skin_mm;
  for (double offset : NeedleMarkings::Equal(num_points, g.spacing_mm, 0.0).EdgeOffsets()) {
    truth.edges_image.push_back(target - (truth.target_to_first_edge_mm + offset) * d);
  }
  return truth;
}

Eigen::Vector3d MiddleEdge(const NeedleTruth& truth) {
  return 0.5 * (truth.edges_image.front() + truth.edges_image.back());
}

// What the tracker believes T_image_camera is.
RigidTransform Believed(const RigidTransform& T_image_camera, const CalibrationError& e) {
  if (e.pivot == CalibrationErrorPivot::kCameraCentre) {
    return T_image_camera * RigidTransform(e.rotation, Eigen::Vector3d::Zero());
  }
  const Eigen::Matrix3d& R = T_image_camera.rotation();
  return RigidTransform(R * e.rotation * R.transpose(), Eigen::Vector3d::Zero()) * T_image_camera;
}

int EdgesOutside(const LensModel& lens, const RigidTransform& T_camera_image, const NeedleTruth& truth) {
  int outside = 0;
  for (const Eigen::Vector3d& p : truth.edges_image) {
    const Eigen::Vector3d q = T_camera_image * p;
    if (q.z() <= 0) {
      ++outside;
      continue;
    }
    const Eigen::Vector2d u = lens.Project(q);
    if (u.x() < 0 || u.y() < 0 || u.x() > lens.imager().width || u.y() > lens.imager().height) ++outside;
  }
  return outside;
}

// The farthest edge's distance if every edge of every configuration is in
// view from `placement`, else nullopt.
std::optional<double> FarthestEdgeInView(const LensModel& lens, const SensitivityGeometry& g,
                                         const CameraPlacement& placement, const std::vector<NeedleTruth>& truths) {
  const RigidTransform T_camera_image = SensitivityCameraPose(g, placement).inverse();
  double farthest = 0;
  for (const NeedleTruth& truth : truths) {
    if (EdgesOutside(lens, T_camera_image, truth) > 0) return std::nullopt;
    for (const Eigen::Vector3d& p : truth.edges_image) farthest = std::max(farthest, (T_camera_image * p).norm());
  }
  return farthest;
}

std::vector<NeedleTruth> TruthsOf(const SensitivityGeometry& g, const NeedleConfiguration& base,
                                  const std::vector<NeedleConfiguration>& configs) {
  std::vector<NeedleTruth> truths;
  for (const NeedleConfiguration& c : configs) truths.push_back(MakeNeedleTruth(g, base, c));
  return truths;
}

std::vector<NeedleConfiguration> TiltConfigurations(const SensitivityOptions& o) {
  std::vector<NeedleConfiguration> configs;
  for (double t : o.tilts_deg) {
    NeedleConfiguration c = o.base;
    c.tilt_deg = t;
    configs.push_back(c);
  }
  return configs;
}

void AddScenario(std::vector<SensitivityRow>* rows, const std::string& name, double value, SensitivityRow row) {
  row.scenario = name;
  row.value = value;
  rows->push_back(std::move(row));
}

size_t IndexOfLeast(const std::vector<SensitivityRow>& rows, double SensitivityRow::*measure) {
  return std::min_element(rows.begin(), rows.end(),
                          [&](const SensitivityRow& a, const SensitivityRow& b) { return a.*measure < b.*measure; }) -
         rows.begin();
}

}  // namespace

LensModel SensitivityPinholeCamera() {
  const LensModel paper = NeedlePaperCamera();
  return LensModel("LENSMODEL_PINHOLE", {paper.fx(), paper.fy(), paper.cx(), paper.cy()}, paper.imager());
}

NeedleTruth MakeNeedleTruth(const SensitivityGeometry& g, const NeedleConfiguration& base,
                            const NeedleConfiguration& c) {
  const Eigen::Vector3d d = InsertionDirection(c);
  if (g.pivot == NeedlePivot::kTarget) return EdgesFrom(g, Eigen::Vector3d(0, c.depth_mm, 0), d, c.num_points);
  // The base case's middle edge stays put: the line through it along d
  // meets the image plane at the new target.
  SensitivityGeometry about_target = g;
  about_target.pivot = NeedlePivot::kTarget;
  const Eigen::Vector3d middle = MiddleEdge(MakeNeedleTruth(about_target, base, base));
  NeedleTruth truth = EdgesFrom(g, middle - (middle.z() / d.z()) * d, d, c.num_points);
  // Keep the middle edge where it was (the visible edges do not slide).
  const Eigen::Vector3d shift = middle - MiddleEdge(truth);
  for (Eigen::Vector3d& p : truth.edges_image) p += shift;
  truth.target_to_first_edge_mm -= shift.dot(d);
  return truth;
}

RigidTransform SensitivityCameraPose(const SensitivityGeometry& g, const CameraPlacement& placement) {
  const double a = Radians(g.camera_to_plane_deg);
  const Eigen::Vector3d z(0, std::cos(a), std::sin(a));  // down and away from the image plane
  // y along the image's lateral axis, so x (the image's long side) runs
  // along the needle's projection: the edges spread over the wide side.
  const Eigen::Vector3d y = Eigen::Vector3d::UnitX();
  Eigen::Matrix3d R;
  R << y.cross(z), y, z;
  return {R, Eigen::Vector3d(0, -placement.height_mm, placement.elevation_mm)};
}

CameraPlacement CameraViewingMiddleEdge(const SensitivityGeometry& g, const NeedleConfiguration& base,
                                        const NeedleConfiguration& config, double distance_mm) {
  const double a = Radians(g.camera_to_plane_deg);
  const Eigen::Vector3d centre =
      MiddleEdge(MakeNeedleTruth(g, base, config)) - distance_mm * Eigen::Vector3d(0, std::cos(a), std::sin(a));
  return {-centre.y(), centre.z()};
}

std::optional<CameraPlacement> FitCameraToFieldOfView(const LensModel& lens, const SensitivityGeometry& g,
                                                      const NeedleConfiguration& base,
                                                      const std::vector<NeedleConfiguration>& configs) {
  const std::vector<NeedleTruth> truths = TruthsOf(g, base, configs);
  std::optional<CameraPlacement> best;
  double best_distance = 0;
  auto search = [&](double h0, double h1, double e0, double e1, double step) {
    for (double h = h0; h <= h1 + 1e-9; h += step) {
      for (double e = e0; e <= e1 + 1e-9; e += step) {
        const std::optional<double> d = FarthestEdgeInView(lens, g, {h, e}, truths);
        if (d && (!best || *d < best_distance)) {
          best = CameraPlacement{h, e};
          best_distance = *d;
        }
      }
    }
  };
  search(0, 250, -100, 250, 2);  // coarse, then 0.5 mm around the best
  if (best) {
    const CameraPlacement coarse = *best;
    search(std::max(0.0, coarse.height_mm - 2), coarse.height_mm + 2, coarse.elevation_mm - 2,
           coarse.elevation_mm + 2, 0.5);
  }
  return best;
}

CameraPlacement StudyCameraPlacement(const LensModel& lens, const SensitivityOptions& o) {
  if (o.camera) return *o.camera;
  const std::optional<CameraPlacement> fit = FitCameraToFieldOfView(lens, o.geometry, o.base, TiltConfigurations(o));
  if (!fit) {
    throw std::invalid_argument("no camera placement on the transducer keeps the needle's edges inside the " +
                                std::to_string(lens.imager().width) + "x" + std::to_string(lens.imager().height) +
                                " imager over the tilt curve; give the placement");
  }
  return *fit;
}

SensitivityRow EvaluateConfiguration(const LensModel& lens, const SensitivityGeometry& geometry,
                                     const RigidTransform& T_image_camera, const NeedleConfiguration& base,
                                     const NeedleConfiguration& config, double sigma_px,
                                     const CalibrationError& error, int trials, std::uint64_t seed) {
  const NeedleTruth truth = MakeNeedleTruth(geometry, base, config);
  const NeedleMarkings markings =
      NeedleMarkings::Equal(config.num_points, geometry.spacing_mm, truth.target_to_first_edge_mm);
  const RigidTransform T_camera_image = T_image_camera.inverse();
  const RigidTransform believed = Believed(T_image_camera, error);
  const Eigen::Vector3d true_direction = -InsertionDirection(config);  // tip to hub, as the pose's U
  std::vector<Eigen::Vector2d> clean;
  for (const Eigen::Vector3d& p : truth.edges_image) clean.push_back(lens.Project(T_camera_image * p));

  SensitivityRow row;
  row.target_depth_mm = truth.target_image.y();
  row.camera_to_edges_mm = (T_camera_image * MiddleEdge(truth)).norm();
  row.edges_to_target_mm = (MiddleEdge(truth) - truth.target_image).norm();
  row.edges_outside_imager = EdgesOutside(lens, T_camera_image, truth);

  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, sigma_px);
  double sum = 0, sum_sq = 0, line_sq = 0, tip_sq = 0, direction_sq = 0;
  const int n = sigma_px > 0 ? trials : 1;
  for (int t = 0; t < n; ++t) {
    std::vector<Eigen::Vector2d> q = clean;
    if (sigma_px > 0) {
      for (Eigen::Vector2d& x : q) x += Eigen::Vector2d(noise(rng), noise(rng));
    }
    try {
      const NeedlePose pose = SolveNeedlePose(lens, q, markings);
      const NeedleLine line = pose.Line().Transformed(believed);
      const std::optional<Eigen::Vector3d> target = line.IntersectZPlane();
      if (!target) {
        ++row.failures;
        continue;
      }
      const double e = (*target - truth.target_image).norm();
      sum += e;
      sum_sq += e * e;
      const Eigen::Vector3d u = line.direction.normalized();
      const Eigen::Vector3d w = truth.target_image - line.point;
      line_sq += (w - w.dot(u) * u).squaredNorm();
      tip_sq += (believed * pose.tip_camera - truth.target_image).squaredNorm();
      const double angle = std::acos(std::clamp(u.dot(true_direction), -1.0, 1.0));
      direction_sq += angle * angle;
      ++row.trials;
    } catch (const NeedlePoseError&) {
      ++row.failures;
    }
  }
  if (row.trials > 0) {
    row.mean_error_mm = sum / row.trials;
    row.rms_error_mm = std::sqrt(sum_sq / row.trials);
    row.rms_line_distance_mm = std::sqrt(line_sq / row.trials);
    row.rms_tip_error_mm = std::sqrt(tip_sq / row.trials);
    row.rms_direction_deg = std::sqrt(direction_sq / row.trials) * 180 / M_PI;
  }
  return row;
}

std::vector<SensitivityRow> RunSensitivityStudy(const LensModel& lens, const SensitivityOptions& o) {
  const RigidTransform T_image_camera = SensitivityCameraPose(o.geometry, StudyCameraPlacement(lens, o));
  std::vector<SensitivityRow> rows;
  // Each curve point draws from its own seed (o.seed, o.seed + 1, ... in
  // the order below), so the curves' noise is independent.
  std::uint64_t seed = o.seed;
  auto sweep = [&](const std::string& name, const auto& values, auto set) {
    for (const auto v : values) {
      NeedleConfiguration c = o.base;
      set(c, v);
      AddScenario(&rows, name, v,
                  EvaluateConfiguration(lens, o.geometry, T_image_camera, o.base, c, o.edge_sigma_px, {}, o.trials,
                                        seed++));
    }
  };
  sweep("depth", o.depths_mm, [](NeedleConfiguration& c, double v) { c.depth_mm = v; });
  sweep("tilt", o.tilts_deg, [](NeedleConfiguration& c, double v) { c.tilt_deg = v; });
  sweep("yaw", o.yaws_deg, [](NeedleConfiguration& c, double v) { c.yaw_deg = v; });
  sweep("points", o.point_counts, [](NeedleConfiguration& c, int v) { c.num_points = v; });
  const char* axis_names[] = {"calibration-alpha", "calibration-beta", "calibration-gamma"};
  for (int axis = 0; axis < 3; ++axis) {
    const CalibrationError error{
        Eigen::AngleAxisd(Radians(o.calibration_error_deg), Eigen::Vector3d::Unit(axis)).toRotationMatrix(),
        o.calibration_pivot};
    for (double v : o.depths_mm) {
      NeedleConfiguration c = o.base;
      c.depth_mm = v;
      AddScenario(&rows, axis_names[axis], v,
                  EvaluateConfiguration(lens, o.geometry, T_image_camera, o.base, c, 0.0, error, 1, 0));
    }
  }
  return rows;
}

std::vector<SensitivityRow> TiltCurve(const LensModel& lens, const SensitivityOptions& o,
                                      const CameraForConfiguration& camera) {
  std::vector<SensitivityRow> rows;
  std::uint64_t seed = o.seed;
  for (const NeedleConfiguration& c : TiltConfigurations(o)) {
    AddScenario(&rows, "tilt", c.tilt_deg,
                EvaluateConfiguration(lens, o.geometry, camera(c), o.base, c, o.edge_sigma_px, {}, o.trials, seed++));
  }
  return rows;
}

PlacementSurvey SurveyCameraPlacements(const LensModel& lens, const SensitivityOptions& o, double max_distance_mm,
                                       double grid_mm) {
  PlacementSurvey survey;
  survey.tilts_deg = o.tilts_deg;
  const size_t n = o.tilts_deg.size();
  survey.least_intersection.assign(n, 0);
  survey.least_line_distance.assign(n, 0);
  survey.least_tip.assign(n, 0);
  survey.least_ratio_last_to_others = INFINITY;
  survey.last_error_where_least_mm = INFINITY;
  const std::vector<NeedleTruth> truths = TruthsOf(o.geometry, o.base, TiltConfigurations(o));
  for (double h = 0; h <= 220 + 1e-9; h += grid_mm) {
    for (double e = -80; e <= 220 + 1e-9; e += grid_mm) {
      const CameraPlacement placement{h, e};
      const std::optional<double> farthest = FarthestEdgeInView(lens, o.geometry, placement, truths);
      if (!farthest || *farthest > max_distance_mm) continue;
      const RigidTransform T = SensitivityCameraPose(o.geometry, placement);
      const std::vector<SensitivityRow> curve = TiltCurve(lens, o, [&](const NeedleConfiguration&) { return T; });
      ++survey.placements;
      const size_t least = IndexOfLeast(curve, &SensitivityRow::rms_error_mm);
      ++survey.least_intersection[least];
      if (least + 1 == n) {
        survey.last_error_where_least_mm = std::min(survey.last_error_where_least_mm, curve.back().rms_error_mm);
      }
      ++survey.least_line_distance[IndexOfLeast(curve, &SensitivityRow::rms_line_distance_mm)];
      ++survey.least_tip[IndexOfLeast(curve, &SensitivityRow::rms_tip_error_mm)];
      const std::vector<SensitivityRow> others(curve.begin(), curve.end() - 1);
      survey.least_ratio_last_to_others =
          std::min(survey.least_ratio_last_to_others,
                   curve.back().rms_error_mm / others[IndexOfLeast(others, &SensitivityRow::rms_error_mm)].rms_error_mm);
    }
  }
  return survey;
}

PlacementError CalibrationErrorOverPlacements(const LensModel& lens, const SensitivityOptions& o, int axis,
                                              double depth_mm, CalibrationErrorPivot pivot) {
  const CalibrationError error{
      Eigen::AngleAxisd(Radians(o.calibration_error_deg), Eigen::Vector3d::Unit(axis)).toRotationMatrix(), pivot};
  NeedleConfiguration deep = o.base;
  deep.depth_mm = depth_mm;
  const std::vector<NeedleTruth> base_truth = TruthsOf(o.geometry, o.base, {o.base});
  PlacementError least{INFINITY, {}};
  for (double h = 0; h <= 220; h += 1) {
    for (double e = -80; e <= 220; e += 1) {
      if (!FarthestEdgeInView(lens, o.geometry, {h, e}, base_truth)) continue;
      const RigidTransform T = SensitivityCameraPose(o.geometry, {h, e});
      const SensitivityRow row = EvaluateConfiguration(lens, o.geometry, T, o.base, deep, 0.0, error, 1, 0);
      if (row.trials == 1 && row.rms_error_mm < least.error_mm) least = {row.rms_error_mm, {h, e}};
    }
  }
  return least;
}

}  // namespace calbench
