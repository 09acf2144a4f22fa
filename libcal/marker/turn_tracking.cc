#include "libcal/marker/turn_tracking.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace calbench {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool SameGrid(const Volume& a, const VolumeGeometry& expected) {
  return a.size == expected.size && ((a.spacing - expected.spacing).cwiseQuotient(expected.spacing).cwiseAbs().maxCoeff() <= 1e-4);
}

// Two segmented axes agree: directions within the angle, each line through
// the other's point within the distance.
bool AxesAgree(const Line3& a, const Line3& b, double cos_angle, double distance_mm) {
  return std::abs(a.direction.dot(b.direction)) >= cos_angle && a.Distance(b.point) <= distance_mm &&
         b.Distance(a.point) <= distance_mm;
}

// The axis most segmented axes agree with, then the mean of those agreeing
// (directions toward the tip, so no sign flips; points on their own lines,
// so their mean is on the mean line to first order). Exhaustive: a turn has
// a few hundred frames.
std::optional<Line3> ConsensusAxis(const std::vector<std::optional<Line3>>& axes, const TurnTrackingOptions& o,
                                   std::vector<bool>& inlier) {
  const double cos_angle = std::cos(o.axis_inlier_deg * std::numbers::pi / 180);
  std::size_t best = axes.size();
  int best_count = 0;
  for (std::size_t i = 0; i < axes.size(); ++i) {
    if (!axes[i]) continue;
    int count = 0;
    for (const std::optional<Line3>& b : axes) count += b && AxesAgree(*axes[i], *b, cos_angle, o.axis_inlier_mm);
    if (count > best_count) best = i, best_count = count;
  }
  inlier.assign(axes.size(), false);
  if (best_count < o.min_axis_frames) return std::nullopt;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero(), point = Eigen::Vector3d::Zero();
  for (std::size_t j = 0; j < axes.size(); ++j) {
    if (!axes[j] || !AxesAgree(*axes[best], *axes[j], cos_angle, o.axis_inlier_mm)) continue;
    inlier[j] = true;
    const double sign = axes[j]->direction.dot(axes[best]->direction) < 0 ? -1 : 1;
    direction += sign * axes[j]->direction.normalized();
    point += axes[j]->point / best_count;
  }
  return Line3{point, direction.normalized()};
}

// s along the frame's z_A where its axis crosses y = 0 (0 when it does not).
double CrossingOfPlaneY0(const ShaftFrame& frame) {
  const Eigen::Vector3d origin = frame.origin(), z = frame.z_axis();
  return std::abs(z.y()) < 1e-9 ? 0.0 : -origin.y() / z.y();
}

}  // namespace

const char* ToString(TurnFrameStatus status) {
  switch (status) {
    case TurnFrameStatus::kUsed: return "used";
    case TurnFrameStatus::kUnreadable: return "unreadable";
    case TurnFrameStatus::kWrongGeometry: return "wrong_geometry";
    case TurnFrameStatus::kNotDetected: return "not_detected";
    case TurnFrameStatus::kShapeMismatch: return "shape_mismatch";
    case TurnFrameStatus::kJump: return "jump";
    case TurnFrameStatus::kTentative: return "tentative";
  }
  return "?";
}

int TurnTrack::Count(TurnFrameStatus status) const {
  return static_cast<int>(std::count_if(frames.begin(), frames.end(), [&](const TurnFrame& f) { return f.status == status; }));
}

TurnTrack TrackTurn(const PoseSolver& solver, const MarkerLocation& where, const std::vector<TurnReading>& readings,
                    const TurnVolumeReader& read_volume, const VolumeGeometry& geometry,
                    const TurnTrackingOptions& options) {
  if (readings.empty()) throw std::invalid_argument("TrackTurn: no frames");
  for (std::size_t k = 1; k < readings.size(); ++k) {
    if (!(readings[k].time_s > readings[k - 1].time_s))
      throw std::invalid_argument("TrackTurn: frame " + std::to_string(k) + "'s time does not increase");
  }
  const std::size_t n_frames = readings.size();
  const int n = solver.shape().ridges();
  const MarkerTrackerOptions& to = options.tracker;
  TurnTrack track;
  track.frames.resize(n_frames);
  track.recording.where = where;
  for (const TurnReading& r : readings)
    track.recording.samples.push_back({r.encoder_theta, r.t, Eigen::VectorXd::Constant(n, kNaN)});

  VolumeGeometry expected = geometry;
  ShaftSegmentationOptions segmentation = to.segmentation;
  segmentation.apex = geometry.apex;
  const uint64_t seed = segmentation.seed;
  std::vector<bool> readable(n_frames, false);
  // A frame's volume, or nullopt with the frame named (unreadable, wrong grid).
  auto read = [&](std::size_t k) -> std::optional<Volume> {
    TurnFrame& f = track.frames[k];
    try {
      Volume v = read_volume(k);
      if (expected.size == std::array<int, 3>{0, 0, 0}) expected.size = v.size, expected.spacing = v.spacing;
      if (!SameGrid(v, expected)) {
        f.status = TurnFrameStatus::kWrongGeometry;
        f.detail = "frame " + std::to_string(k) + ": the volume's grid differs from the turn's first volume's";
        return std::nullopt;
      }
      return v;
    } catch (const std::exception& e) {
      f.status = TurnFrameStatus::kUnreadable;
      f.detail = "frame " + std::to_string(k) + ": " + e.what();
      return std::nullopt;
    }
  };

  // 1. Every frame's own axis, then the turn's.
  std::vector<std::optional<Line3>> axes(n_frames);
  int segmented = 0;
  for (std::size_t k = 0; k < n_frames; ++k) {
    const std::optional<Volume> v = read(k);
    if (!v) continue;
    readable[k] = true;
    segmentation.seed = seed + k;
    const ShaftSegmentation s = SegmentShaft(*v, segmentation);
    if (s.ok()) axes[k] = s.axis, ++segmented;
  }
  std::vector<bool> inlier;
  const std::optional<Line3> axis = ConsensusAxis(axes, options, inlier);
  if (!axis) {
    std::ostringstream m;
    m << "no shaft axis common to the turn: " << segmented << " of " << n_frames
      << " volumes segmented, fewer than " << options.min_axis_frames << " agree within " << options.axis_inlier_deg
      << " deg and " << options.axis_inlier_mm << " mm";
    track.reason = m.str();
    return track;
  }
  for (std::size_t k = 0; k < n_frames; ++k) track.frames[k].axis_inlier = inlier[k];
  track.axis_frames = static_cast<int>(std::count(inlier.begin(), inlier.end(), true));

  // 2. The ridges on that axis, tracked.
  PoseFilterOptions filter_options = to.filter;
  filter_options.lost_after = options.lost_after;
  PoseFilter filter(filter_options);
  int confirmed = 0;
  bool have_frame = false;
  for (std::size_t k = 0; k < n_frames; ++k) {
    TurnFrame& f = track.frames[k];
    const TurnReading& reading = readings[k];
    auto coast = [&](TurnFrameStatus status, const std::string& detail) {
      f.status = status;
      f.detail = "frame " + std::to_string(k) + ": " + detail;
      f.filter = filter.Coast(reading.time_s).status;
      f.mahalanobis2 = kNaN;
    };
    if (!readable[k]) {
      f.filter = filter.Coast(reading.time_s).status;
      continue;
    }
    const std::optional<Volume> v = read(k);
    if (!v) {
      f.filter = filter.Coast(reading.time_s).status;
      continue;
    }
    const std::optional<ShaftFrame> frame = ShaftFrameFromAxis(*v, *axis, geometry.apex);
    if (!frame) {
      coast(TurnFrameStatus::kNotDetected, "the turn's axis misses this volume or passes through the apex");
      continue;
    }
    if (!have_frame) {
      track.axis = *frame;
      track.measured_where = ShaftLocation(frame->origin(), frame->z_axis());
      have_frame = true;
    }
    const double s_ref = CrossingOfPlaneY0(*frame);
    const Eigen::Vector3d reference = frame->AxisPoint(s_ref), z_A = frame->z_axis();

    std::optional<RidgePrediction> predicted;
    if (const std::optional<PosePrediction> p = filter.Predict(reading.time_s)) {
      const double theta = WrapAngle(p->pose(kPoseTheta) + reading.encoder_theta);
      const double t = z_A.dot(p->pose.head<3>() - reference) + reading.t;
      predicted.emplace();
      predicted->l = solver.shape().Value(theta).array() + t + s_ref;
      const double slope = solver.shape().Derivative(theta).cwiseAbs().maxCoeff();
      const double var = z_A.dot(p->innovation_covariance.topLeftCorner<3, 3>() * z_A) +
                         slope * slope * p->innovation_covariance(kPoseTheta, kPoseTheta);
      predicted->sigma_mm = std::max(to.min_ridge_sigma_mm, std::sqrt(var));
      predicted->search_margin_mm = std::max(to.ridge_search_margin_mm, 3 * predicted->sigma_mm);
    } else if (options.initial_ridges) {
      predicted = options.initial_ridges;
      predicted->l = predicted->l.array() + s_ref;
    }
    const RidgeDetection det = DetectRidges(*v, *frame, solver, to.detection, predicted ? &*predicted : nullptr);
    if (!det.ok()) {
      coast(TurnFrameStatus::kNotDetected, std::string(RidgeStatusName(det.status)) + ": " + det.reason);
      continue;
    }
    // The detection's refined axis is this frame's; the ridges are points
    // on it, measured along the turn's axis from the reference point.
    f.l.resize(n);
    for (int i = 0; i < n; ++i) f.l(i) = z_A.dot(det.frame.AxisPoint(det.l(i)) - reference);
    f.solve = solver.Solve(f.l);
    if (!(f.solve.residual <= to.max_residual_mm)) {
      std::ostringstream m;
      m << "the ridges found do not fit the shape (solve residual " << f.solve.residual << " mm > "
        << to.max_residual_mm << " mm)";
      coast(TurnFrameStatus::kShapeMismatch, m.str());
      continue;
    }
    f.roll_offset = AngleDifference(f.solve.theta, reading.encoder_theta);
    PoseVector z;
    z.head<3>() = reference + (f.solve.t - reading.t) * z_A;
    ShaftAngles(z_A, z(kPosePhi), z(kPosePsi));
    z(kPoseTheta) = f.roll_offset;
    const FilterStep step = filter.Update(reading.time_s, z);
    f.filter = step.status;
    f.mahalanobis2 = step.mahalanobis2;
    confirmed = step.status == FilterStatus::kAccepted ? confirmed + 1 : 0;
    if (step.status == FilterStatus::kReinitialised) {
      std::ostringstream m;
      m << "frame " << k << ": the roll " << f.solve.theta << " rad is " << std::sqrt(step.mahalanobis2)
        << " sigma from the track (a ridge combination one spacing off, or speckle)";
      f.status = TurnFrameStatus::kJump;
      f.detail = m.str();
    } else if (confirmed < to.confirm_after) {
      f.status = TurnFrameStatus::kTentative;
      f.detail = "frame " + std::to_string(k) + ": the track is not yet confirmed";
    } else {
      f.status = TurnFrameStatus::kUsed;
      track.recording.samples[k].l = f.l;
    }
  }
  return track;
}

}  // namespace calbench
