#include "libcal/marker/marker_tracker.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace calbench {
namespace {

std::string Vec(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s << v.x() << " x " << v.y() << " x " << v.z();
  return s.str();
}

std::string Size(const std::array<int, 3>& n) {
  return std::to_string(n[0]) + " x " + std::to_string(n[1]) + " x " + std::to_string(n[2]);
}

// Eq. 37's six pose parameters of a marker at T_im_M whose roll about the
// axis is theta (from frame A).
PoseVector PoseParameters(const RigidTransform& T_im_M, double theta) {
  PoseVector z;
  z.head<3>() = T_im_M.translation();
  ShaftAngles(T_im_M.rotation().col(2), z(kPosePhi), z(kPosePsi));
  z(kPoseTheta) = theta;
  return z;
}

// The marker pose of eq. 37's parameters: frame A of the axis through the
// position along (phi, psi), then T_A_M(theta, t) with t the position's
// distance along z_A from A's origin. nullopt when the axis misses the
// volume.
std::optional<std::pair<RigidTransform, double>> PoseTransform(const Volume& volume, const Eigen::Vector3d& apex,
                                                               const PoseVector& pose) {
  const Eigen::Vector3d p = pose.head<3>();
  const Eigen::Vector3d d = ShaftDirection(pose(kPosePhi), pose(kPosePsi));
  const std::optional<RigidTransform> T_im_A = ShaftFrameA(volume, apex, p, d);
  if (!T_im_A) return std::nullopt;
  const double t = d.dot(p - T_im_A->translation());
  return std::make_pair(*T_im_A * MarkerTransformInA(pose(kPoseTheta), t), t);
}

}  // namespace

const char* ToString(TrackStatus status) {
  switch (status) {
    case TrackStatus::kOk: return "ok";
    case TrackStatus::kJump: return "jump";
    case TrackStatus::kWrongSize: return "wrong_size";
    case TrackStatus::kWrongSpacing: return "wrong_spacing";
    case TrackStatus::kNoShaft: return "no_shaft";
    case TrackStatus::kMarkerOutside: return "marker_outside";
    case TrackStatus::kTooFewRidges: return "too_few_ridges";
    case TrackStatus::kShapeMismatch: return "shape_mismatch";
    case TrackStatus::kUnreadable: return "unreadable";
  }
  return "?";
}

MarkerLocation ShaftLocation(const Eigen::Vector3d& point, const Eigen::Vector3d& direction) {
  const Eigen::Vector3d d = direction.normalized();
  MarkerLocation where{point.x(), point.z(), std::atan2(d.z(), d.y())};
  if (std::abs(d.y()) > 1e-9) {
    const Eigen::Vector3d crossing = point - (point.y() / d.y()) * d;
    where.x = crossing.x();
    where.z = crossing.z();
  }
  return where;
}

MarkerTracker::MarkerTracker(MarkerShape nominal, VolumeGeometry expected, const MarkerTrackerOptions& options)
    : MarkerTracker(PoseSolver(std::move(nominal)), std::nullopt, std::move(expected), options) {}

MarkerTracker::MarkerTracker(ShapeCalibration calibration, VolumeGeometry expected,
                             const MarkerTrackerOptions& options)
    : MarkerTracker(calibration.nominal(), std::move(expected), options) {
  calibration_ = std::move(calibration);
}

MarkerTracker::MarkerTracker(PoseSolver solver, std::optional<ShapeCalibration> calibration, VolumeGeometry expected,
                             const MarkerTrackerOptions& options)
    : solver_(std::move(solver)),
      calibration_(std::move(calibration)),
      expected_(std::move(expected)),
      options_(options),
      filter_(options.filter) {
  options_.segmentation.apex = expected_.apex;
}

PoseSolution MarkerTracker::Solve(const Eigen::VectorXd& l, const MarkerLocation& where) const {
  PoseSolution s = solver_.Solve(l);
  if (!calibration_) return s;
  // Method 1 by fixed point, l - c(theta) = f(theta) + t, with the nominal
  // solver's global search (it picks the branch) ...
  const LocationCorrection c = calibration_->CorrectionAt(where);
  for (int k = 0; k < options_.corrected_solve_iterations; ++k) {
    Eigen::VectorXd corrected = l;
    for (int i = 0; i < l.size(); ++i) corrected(i) -= c.ridges[std::size_t(i)].Value(s.theta);
    const PoseSolution next = solver_.Solve(corrected);
    const bool converged = std::abs(AngleDifference(next.theta, s.theta)) < 1e-9;
    s = next;
    if (converged) break;
  }
  if (s.at_jump) return s;  // the infimum is the jump's limit: no derivative to polish with
  // ... then Newton on || (l - f*(theta))_perp ||^2 with the corrected shape
  // f* itself, which removes the fixed point's bias (the residual times
  // c', ~0.01 rad at 0.1 mm ridge noise); a step that does not lower the
  // residual is halved (it would cross a jump or overshoot).
  const MarkerShape f_star = AddShapeCorrection(shape(), c.ridges, shape().name() + " (corrected)");
  auto squared = [&](double theta) { return OrthogonalToU(l - f_star.Value(theta)).squaredNorm(); };
  double theta = s.theta, g = squared(theta);
  for (int k = 0; k < 10; ++k) {
    const Eigen::VectorXd r = OrthogonalToU(l - f_star.Value(theta));
    const Eigen::VectorXd d1 = OrthogonalToU(f_star.Derivative(theta));
    const Eigen::VectorXd d2 = OrthogonalToU(f_star.SecondDerivative(theta));
    const double slope = -2 * r.dot(d1), curvature = 2 * (d1.squaredNorm() - r.dot(d2));
    if (!(curvature > 0)) break;
    double step = -slope / curvature, next = squared(theta + step);
    for (int halving = 0; halving < 20 && next > g; ++halving) step /= 2, next = squared(theta + step);
    if (!(next <= g)) break;
    theta += step;
    g = next;
    if (std::abs(step) < 1e-12) break;
  }
  s.theta = WrapAngle(theta);
  s.t = (l - f_star.Value(s.theta)).mean();
  s.residual = std::sqrt(g);
  return s;
}

TrackStatus MarkerTracker::CheckGeometry(const Volume& volume, std::string& detail) {
  if (expected_.size == std::array<int, 3>{0, 0, 0}) {
    expected_.size = volume.size;
    expected_.spacing = volume.spacing;
    return TrackStatus::kOk;
  }
  if (volume.size != expected_.size) {
    detail = "the volume has " + Size(volume.size) + " voxels, the sequence " + Size(expected_.size);
    return TrackStatus::kWrongSize;
  }
  const Eigen::Vector3d relative = (volume.spacing - expected_.spacing).cwiseQuotient(expected_.spacing).cwiseAbs();
  if (!(relative.maxCoeff() <= options_.spacing_tolerance)) {
    detail = "the voxel spacing is " + Vec(volume.spacing) + " mm, the sequence's " + Vec(expected_.spacing) + " mm";
    return TrackStatus::kWrongSpacing;
  }
  return TrackStatus::kOk;
}

TrackedVolume MarkerTracker::Coast(TrackedVolume result) {
  const FilterStep step = filter_.Coast(result.time_s);
  result.filter = step.status;
  result.mahalanobis2 = std::numeric_limits<double>::quiet_NaN();
  if (step.status == FilterStatus::kLost && !result.detail.empty())
    result.detail += " (track lost: " + std::to_string(step.frames_without_measurement) + " volumes without a measurement)";
  return result;
}

TrackedVolume MarkerTracker::Skip(double time_s, const std::string& source, TrackStatus status,
                                  const std::string& detail) {
  TrackedVolume r;
  r.index = next_index_++;
  r.time_s = time_s;
  r.source = source;
  r.status = status;
  r.detail = source + ": " + detail;
  return Coast(std::move(r));
}

TrackedVolume MarkerTracker::Track(const Volume& volume, double time_s, const std::string& source, bool keep_images) {
  TrackedVolume r;
  r.index = next_index_++;
  r.time_s = time_s;
  r.source = source;
  auto fail = [&](TrackStatus status, const std::string& detail) {
    r.status = status;
    r.detail = source + ": " + detail;
    return Coast(std::move(r));
  };
  std::string problem;
  if (const TrackStatus s = CheckGeometry(volume, problem); s != TrackStatus::kOk) return fail(s, problem);

  const std::optional<PosePrediction> prediction = filter_.Predict(time_s);
  ShaftSearchRegion region;
  if (prediction) {
    region.axis.point = prediction->pose.head<3>();
    region.axis.direction = ShaftDirection(prediction->pose(kPosePhi), prediction->pose(kPosePsi));
    region.radius_mm = std::max(options_.min_search_radius_mm,
                                prediction->position_radius_mm + options_.shaft_radius_mm);
  }
  ShaftSegmentation seg = SegmentShaft(volume, options_.segmentation, prediction ? &region : nullptr);
  if (!seg.ok() && prediction) seg = SegmentShaft(volume, options_.segmentation, nullptr);  // moved far: search all
  if (keep_images) r.segmentation = seg;
  if (!seg.ok()) return fail(TrackStatus::kNoShaft, std::string("no shaft (") + ShaftStatusName(seg.status) + "): " + seg.reason);
  std::optional<RidgePrediction> ridges;
  if (prediction) {
    const PoseVector& p = prediction->pose;
    ridges.emplace();
    const double t = seg.frame.z_axis().dot(p.head<3>() - seg.frame.origin());
    ridges->l = shape().Value(p(kPoseTheta)).array() + t;
    // Along the axis the position's and the roll's uncertainty add: dl = dt + f'(theta) dtheta.
    const double slope = shape().Derivative(p(kPoseTheta)).cwiseAbs().maxCoeff();
    const Eigen::Vector3d z = seg.frame.z_axis();
    const double var = z.dot(prediction->innovation_covariance.topLeftCorner<3, 3>() * z) +
                       slope * slope * prediction->innovation_covariance(kPoseTheta, kPoseTheta);
    ridges->sigma_mm = std::max(options_.min_ridge_sigma_mm, std::sqrt(var));
    ridges->search_margin_mm = std::max(options_.ridge_search_margin_mm, 3 * ridges->sigma_mm);
  }
  RidgeDetection det = DetectRidges(volume, seg.frame, solver_, options_.detection, ridges ? &*ridges : nullptr);
  if (keep_images) r.detection = det;
  if (!det.ok()) {
    const TrackStatus s =
        det.status == RidgeStatus::kSliceOutsideVolume ? TrackStatus::kMarkerOutside : TrackStatus::kTooFewRidges;
    return fail(s, std::string(RidgeStatusName(det.status)) + ": " + det.reason);
  }
  if (det.pose.residual > options_.max_residual_mm) {
    std::ostringstream m;
    m << "the " << det.l.size() << " ridges found do not fit the marker shape " << shape().name() << " (solve residual "
      << det.pose.residual << " mm > " << options_.max_residual_mm << " mm): not the marker";
    return fail(TrackStatus::kShapeMismatch, m.str());
  }

  // The detection refines the axis on the slice: its frame A is the one l is measured in.
  const RigidTransform T_im_A = det.frame.T_im_A;
  const Eigen::Vector3d z_A = det.frame.z_axis();
  MarkerMeasurement m;
  m.T_im_A = T_im_A;
  m.l = det.l;
  m.nominal = det.pose;
  m.ambiguous = det.ambiguous;
  m.where = ShaftLocation(T_im_A.translation() + det.pose.t * z_A, z_A);
  m.solve = Solve(det.l, m.where);
  m.T_im_M = T_im_A * MarkerTransformInA(m.solve.theta, m.solve.t);
  m.pose = PoseParameters(m.T_im_M, m.solve.theta);

  const FilterStep step = filter_.Update(time_s, m.pose);
  r.filter = step.status;
  r.mahalanobis2 = step.mahalanobis2;
  r.status = step.status == FilterStatus::kReinitialised ? TrackStatus::kJump : TrackStatus::kOk;
  confirmed_ = step.status == FilterStatus::kAccepted ? confirmed_ + 1 : 0;
  r.tentative = confirmed_ < options_.confirm_after;
  if (r.status == TrackStatus::kJump) {
    std::ostringstream d;
    d << source << ": the measurement is " << std::sqrt(step.mahalanobis2)
      << " sigma from the prediction (innovation threshold " << std::sqrt(options_.filter.innovation_gate)
      << "): the filter restarted at it";
    r.detail = d.str();
  }
  r.pose = *step.pose;
  r.pose_covariance = step.covariance;
  if (const auto T = PoseTransform(volume, expected_.apex, *r.pose)) {
    r.T_im_M = T->first;
    r.t = T->second;
  } else {
    r.T_im_M = m.T_im_M;
    r.t = m.solve.t;
  }
  r.theta = (*r.pose)(kPoseTheta);
  r.measured = std::move(m);
  return r;
}

LocationRecording RecordingFromTrack(const MarkerLocation& where, const std::vector<TrackedVolume>& volumes,
                                     const std::vector<double>& encoder_theta, const std::vector<double>& shaft_t,
                                     int ridges) {
  if (encoder_theta.size() != volumes.size() || shaft_t.size() != volumes.size())
    throw std::invalid_argument("RecordingFromTrack: " + std::to_string(volumes.size()) + " volumes, " +
                                std::to_string(encoder_theta.size()) + " encoder angles, " +
                                std::to_string(shaft_t.size()) + " shaft displacements");
  LocationRecording recording;
  recording.where = where;
  for (std::size_t k = 0; k < volumes.size(); ++k) {
    RidgeSample s;
    s.theta = encoder_theta[k];
    s.t = shaft_t[k];
    const bool measured = volumes[k].measured && volumes[k].measured->l.size() == ridges;
    s.l = measured ? volumes[k].measured->l
                   : Eigen::VectorXd::Constant(ridges, std::numeric_limits<double>::quiet_NaN());
    recording.samples.push_back(std::move(s));
  }
  return recording;
}

}  // namespace calbench
