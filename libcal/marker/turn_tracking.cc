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
  return a.size == expected.size &&
         (a.spacing - expected.spacing).cwiseQuotient(expected.spacing).cwiseAbs().maxCoeff() <= 1e-4;
}

// Two axes agree: directions within the angle, each line through the
// other's point within the distance.
bool AxesAgree(const Line3& a, const Line3& b, double cos_angle, double distance_mm) {
  return std::abs(a.direction.dot(b.direction)) >= cos_angle && a.Distance(b.point) <= distance_mm &&
         b.Distance(a.point) <= distance_mm;
}

// The axis most others agree with, then the mean of those agreeing
// (directions toward the tip; points on their own lines, so their mean is
// on the mean line to first order). Exhaustive: a turn has a few hundred
// frames. nullopt when fewer than min_axis_frames agree.
std::optional<Line3> ConsensusAxis(const std::vector<std::optional<Line3>>& axes, const TurnTrackingOptions& o,
                                   std::vector<bool>& inlier) {
  const double cos_angle = std::cos(o.axis_inlier_deg * std::numbers::pi / 180);
  std::size_t best = 0;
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

// The roll offset (theta - encoder) most detections agree with (within
// window), as the circular mean of those: a wrong combination gives a roll
// far from the marker's, and differently far at each roll.
std::optional<double> ConsensusOffset(const std::vector<std::optional<double>>& offsets, double window,
                                      int min_count) {
  int best_count = 0;
  double best = 0;
  for (const std::optional<double>& a : offsets) {
    if (!a) continue;
    int count = 0;
    for (const std::optional<double>& b : offsets) count += b && std::abs(AngleDifference(*a, *b)) <= window;
    if (count > best_count) best = *a, best_count = count;
  }
  if (best_count == 0 || best_count < min_count) return std::nullopt;
  double sum = 0;
  for (const std::optional<double>& b : offsets)
    if (b && std::abs(AngleDifference(*b, best)) <= window) sum += AngleDifference(*b, best);
  return AngleDifference(best + sum / best_count, 0);
}

// s along the frame's z_A where its axis crosses y = 0 (0 when it does not).
double CrossingOfPlaneY0(const ShaftFrame& frame) {
  const Eigen::Vector3d origin = frame.origin(), z = frame.z_axis();
  return std::abs(z.y()) < 1e-9 ? 0.0 : -origin.y() / z.y();
}

// One frame's detection on the turn's axis: the refined axis (the
// detection's frame) and the ridges on it as points in im.
struct AxisDetection {
  Line3 refined;
  Eigen::Matrix3Xd points;
};

// The ridges predicted at roll theta and shift t from the reference (s_ref
// along frame's z_A), with the given sigma.
RidgePrediction PredictRidges(const MarkerShape& shape, double theta, double t, double s_ref, double sigma_mm,
                              double margin_mm) {
  return RidgePrediction{shape.Value(theta).array() + t + s_ref, sigma_mm, std::max(margin_mm, 3 * sigma_mm)};
}

}  // namespace

const char* ToString(TurnFrameStatus status) {
  switch (status) {
    case TurnFrameStatus::kUsed: return "used";
    case TurnFrameStatus::kPartial: return "partial";
    case TurnFrameStatus::kUnreadable: return "unreadable";
    case TurnFrameStatus::kWrongGeometry: return "wrong_geometry";
    case TurnFrameStatus::kNotDetected: return "not_detected";
    case TurnFrameStatus::kShapeMismatch: return "shape_mismatch";
    case TurnFrameStatus::kJump: return "jump";
  }
  return "?";
}

int TurnTrack::Count(TurnFrameStatus status) const {
  return static_cast<int>(
      std::count_if(frames.begin(), frames.end(), [&](const TurnFrame& f) { return f.status == status; }));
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
  std::optional<Volume> grid;  // the first readable volume's box (no data)
  // A frame's volume, or nullopt with the frame named (unreadable, wrong grid).
  auto read = [&](std::size_t k) -> std::optional<Volume> {
    TurnFrame& f = track.frames[k];
    try {
      Volume v = read_volume(k);
      if (!grid) grid = Volume{v.size, v.spacing, v.origin, {}};
      if (expected.size == std::array<int, 3>{0, 0, 0}) expected.size = v.size, expected.spacing = v.spacing;
      if (!SameGrid(v, expected)) {
        f.status = TurnFrameStatus::kWrongGeometry;
        f.detail = "frame " + std::to_string(k) + ": the volume's grid differs from the turn's";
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
  ShaftSegmentationOptions segmentation = to.segmentation;
  segmentation.apex = geometry.apex;
  std::vector<std::optional<Line3>> axes(n_frames);
  int segmented = 0, attempted = 0;
  for (std::size_t k = 0; k < n_frames; k += std::size_t(std::max(1, options.axis_stride))) {
    const std::optional<Volume> v = read(k);
    if (!v) continue;
    segmentation.seed = to.segmentation.seed + k;
    ++attempted;
    const ShaftSegmentation s = SegmentShaft(*v, segmentation);
    if (s.ok()) axes[k] = s.axis, ++segmented;
  }
  std::vector<bool> inlier;
  const std::optional<Line3> axis = ConsensusAxis(axes, options, inlier);
  std::optional<ShaftFrame> frame;
  if (axis && grid) frame = ShaftFrameFromAxis(*grid, *axis, geometry.apex);
  if (!frame) {
    std::ostringstream m;
    m << "no shaft axis common to the turn: " << segmented << " of " << attempted << " volumes segmented, "
      << (axis ? "the axis misses the volume or passes through the apex"
               : "fewer than " + std::to_string(options.min_axis_frames) + " agree within " +
                     std::to_string(options.axis_inlier_deg) + " deg and " + std::to_string(options.axis_inlier_mm) +
                     " mm");
    track.reason = m.str();
    return track;
  }
  for (std::size_t k = 0; k < n_frames; ++k) track.frames[k].axis_inlier = inlier[k];
  track.axis_frames = static_cast<int>(std::count(inlier.begin(), inlier.end(), true));
  track.axis = *frame;
  double s_ref = CrossingOfPlaneY0(*frame);
  Eigen::Vector3d reference = frame->AxisPoint(s_ref), z_A = frame->z_axis();

  // The ridges along the turn's axis (from its y = 0 crossing) and their
  // solve, from a detection.
  auto measure = [&](TurnFrame& f, const AxisDetection& d, double encoder_theta) {
    f.l.resize(n);
    for (int i = 0; i < n; ++i) f.l(i) = z_A.dot(d.points.col(i) - reference);
    f.solve = solver.Solve(f.l);
    f.roll_offset = AngleDifference(f.solve.theta, encoder_theta);
  };
  // A roll within the gate's reach of the track's (the filter's theta
  // sigma times the gate's square root: ~0.43 rad by default).
  const double roll_window = std::sqrt(to.filter.innovation_gate) * to.filter.theta_sigma_rad;
  std::vector<std::optional<AxisDetection>> detected(n_frames);
  std::vector<std::vector<Eigen::Vector3d>> candidates(n_frames);  // the last detection's, in im
  std::vector<std::optional<Eigen::Matrix3Xd>> partial(n_frames);   // kPartial frames' ridges (NaN: not seen)
  // A frame off the track: its candidates nearest the ridges predicted at
  // roll theta and shift t, each within shift_window_mm (half a spacing,
  // so a candidate there is that ridge or speckle, never its neighbour).
  auto assign_partial = [&](std::size_t k, double theta, double t) {
    TurnFrame& f = track.frames[k];
    const Eigen::VectorXd l_predicted = solver.shape().Value(theta).array() + t;
    Eigen::Matrix3Xd points = Eigen::Matrix3Xd::Constant(3, n, kNaN);
    std::vector<bool> taken(candidates[k].size(), false);
    int seen = 0;
    for (int i = 0; i < n; ++i) {
      std::size_t best = candidates[k].size();
      double best_distance = options.shift_window_mm;
      for (std::size_t c = 0; c < candidates[k].size(); ++c) {
        const double distance = std::abs(z_A.dot(candidates[k][c] - reference) - l_predicted(i));
        if (!taken[c] && distance <= best_distance) best = c, best_distance = distance;
      }
      if (best == candidates[k].size()) continue;
      taken[best] = true;
      points.col(i) = candidates[k][best];
      ++seen;
    }
    if (seen < options.min_partial_ridges) return;
    if (seen == n) {
      // All of them: a measurement like any other, on the track or not.
      Eigen::VectorXd l(n);
      for (int i = 0; i < n; ++i) l(i) = z_A.dot(points.col(i) - reference);
      const PoseSolution p = solver.Solve(l);
      if (!(p.residual <= to.max_residual_mm) || std::abs(AngleDifference(WrapAngle(p.theta), theta)) > roll_window ||
          std::abs(p.t - t) > options.shift_window_mm)
        return;
    }
    partial[k] = points;
    f.status = TurnFrameStatus::kPartial;
    f.detail = "frame " + std::to_string(k) + ": " + std::to_string(seen) + " of " + std::to_string(n) +
               " ridges taken from the candidates at the track's prediction (" + f.detail + ")";
  };
  RidgeDetectionOptions untracked_detection = to.detection;
  RidgeDetectionOptions tracked_detection = to.detection;
  tracked_detection.min_height_mm = std::min(to.detection.min_height_mm, options.tracked_min_height_mm);
  auto detect = [&](std::size_t k, const Volume& v, const RidgePrediction* prediction, bool tracked) {
    TurnFrame& f = track.frames[k];
    detected[k].reset();
    f.l.resize(0);
    const RidgeDetection det = DetectRidges(v, *frame, solver, tracked ? tracked_detection : untracked_detection, prediction);
    candidates[k].clear();
    for (const RidgeCandidate& c : det.candidates) candidates[k].push_back(det.frame.AxisPoint(c.l));
    if (!det.ok()) {
      f.status = TurnFrameStatus::kNotDetected;
      f.detail = "frame " + std::to_string(k) + ": " + RidgeStatusName(det.status) + ": " + det.reason;
      return;
    }
    AxisDetection d{Line3{det.frame.origin(), det.frame.z_axis()}, Eigen::Matrix3Xd(3, n)};
    for (int i = 0; i < n; ++i) d.points.col(i) = det.frame.AxisPoint(det.l(i));
    measure(f, d, readings[k].encoder_theta);
    if (!(f.solve.residual <= to.max_residual_mm)) {
      std::ostringstream m;
      m << "frame " << k << ": the ridges found do not fit the shape (solve residual " << f.solve.residual
        << " mm > " << to.max_residual_mm << " mm)";
      f.status = TurnFrameStatus::kShapeMismatch;
      f.detail = m.str();
      return;
    }
    detected[k] = std::move(d);
  };

  // 2. The frames detected on that axis with the initial prior only (every
  // anchor_stride-th: all are detected again on the refined axis); the
  // roll offset most of them agree with anchors the track.
  std::vector<std::optional<double>> offsets(n_frames);
  const std::size_t anchor_stride = options.refine_once ? std::size_t(std::max(1, options.anchor_stride)) : 1;
  int anchor_frames = 0;
  for (std::size_t k = 0; k < n_frames; k += anchor_stride) {
    const std::optional<Volume> v = read(k);
    if (!v) continue;
    ++anchor_frames;
    std::optional<RidgePrediction> prior = options.initial_ridges;
    if (prior) prior->l = prior->l.array() + s_ref;
    detect(k, *v, prior ? &*prior : nullptr, false);
    if (detected[k]) offsets[k] = track.frames[k].roll_offset;
  }
  const int min_anchor = std::max(options.min_axis_frames,
                                  static_cast<int>(std::ceil(options.min_anchor_fraction * anchor_frames)));
  const std::optional<double> anchor = ConsensusOffset(offsets, roll_window, min_anchor);
  if (!anchor) {
    const auto found = std::count_if(offsets.begin(), offsets.end(), [](const auto& o) { return o.has_value(); });
    std::ostringstream m;
    m << "no marker roll common to the turn: ridges found in " << found << " of " << anchor_frames
      << " volumes, fewer than " << min_anchor << " agree on the roll relative to the encoder within " << roll_window
      << " rad (the marker not in view, or not turning with the encoder)";
    track.reason = m.str();
  }
  if (anchor && options.refine_once) {
    // The detections' refined axes (PCA's axis moved from the echoing top
    // of the shaft to its centre, per frame) averaged: the axis the track
    // detects on, without refining it again per frame (a refinement's own
    // scatter would move the slice, and the ridges with it).
    std::vector<std::optional<Line3>> refined(n_frames);
    for (std::size_t k = 0; k < n_frames; ++k)
      if (offsets[k] && std::abs(AngleDifference(*offsets[k], *anchor)) <= roll_window) refined[k] = detected[k]->refined;
    std::vector<bool> unused;
    if (const std::optional<Line3> line = ConsensusAxis(refined, options, unused)) {
      if (const std::optional<ShaftFrame> f = ShaftFrameFromAxis(*grid, *line, geometry.apex)) {
        frame = f;
        s_ref = CrossingOfPlaneY0(*frame);
        reference = frame->AxisPoint(s_ref), z_A = frame->z_axis();
        for (std::size_t k = 0; k < n_frames; ++k) {
          if (!detected[k]) continue;
          measure(track.frames[k], *detected[k], readings[k].encoder_theta);
          detected[k].reset();  // detected again on the refined axis
        }
        untracked_detection.surface_radius_mm = tracked_detection.surface_radius_mm = kNaN;
      }
    }
  }
  // The shift along the shaft (t - the reading's) of those agreeing: their
  // median (a combination one ridge off has the roll nearly right and t a
  // spacing off).
  double anchor_t = 0;
  if (anchor) {
    std::vector<double> shifts;
    for (std::size_t k = 0; k < n_frames; ++k) {
      if (offsets[k] && std::abs(AngleDifference(*offsets[k], *anchor)) <= roll_window)
        shifts.push_back(track.frames[k].solve.t - readings[k].t);
    }
    std::nth_element(shifts.begin(), shifts.begin() + std::ptrdiff_t(shifts.size() / 2), shifts.end());
    anchor_t = shifts[shifts.size() / 2];
  }
  auto on_track = [&](const TurnFrame& f, double offset, double shift) {
    return std::abs(AngleDifference(f.roll_offset, offset)) <= roll_window &&
           std::abs(f.solve.t - shift) <= options.shift_window_mm;
  };

  // 3. The track: per frame the filter's prediction (the anchor's while it
  // has no track) plus the encoder's reading is the predicted roll; a first
  // detection that disagrees with it is detected again with the predicted
  // ridges; a measurement beyond the gate (of the filter, or of the anchor)
  // is an outlier, not fused. Every measurement fused is on the anchor's
  // track, which the turn's consensus confirmed: none is tentative (a
  // free-hand track's first measurements are, marker_tracker.h).
  PoseFilterOptions filter_options = to.filter;
  filter_options.lost_after = options.lost_after;
  filter_options.theta_acceleration_sigma_rad_s2 = options.roll_offset_acceleration_sigma_rad_s2;
  filter_options.initial_angular_rate_sigma_rad_s = options.roll_offset_rate_sigma_rad_s;
  PoseFilter filter(filter_options);
  for (std::size_t k = 0; k < n_frames && anchor; ++k) {
    TurnFrame& f = track.frames[k];
    const TurnReading& reading = readings[k];
    if (track.frames[k].status == TurnFrameStatus::kWrongGeometry ||
        track.frames[k].status == TurnFrameStatus::kUnreadable) {
      f.filter = filter.Coast(reading.time_s).status;
      continue;
    }
    const std::optional<PosePrediction> prediction = filter.Predict(reading.time_s);
    const double predicted_offset = prediction ? prediction->pose(kPoseTheta) : *anchor;
    const double theta = WrapAngle(predicted_offset + reading.encoder_theta);
    const double t_predicted = prediction ? z_A.dot(prediction->pose.head<3>() - reference) + reading.t
                                          : anchor_t + reading.t;
    const bool agrees = detected[k] && on_track(f, predicted_offset, t_predicted);
    if (!agrees) {
      const std::optional<Volume> v = read(k);
      if (!v) {
        f.filter = filter.Coast(reading.time_s).status;
        continue;
      }
      double sigma = to.min_ridge_sigma_mm;
      if (prediction) {
        const double slope = solver.shape().Derivative(theta).cwiseAbs().maxCoeff();
        const PoseMatrix& S = prediction->innovation_covariance;
        sigma = std::max(sigma, std::sqrt(z_A.dot(S.topLeftCorner<3, 3>() * z_A) +
                                          slope * slope * S(kPoseTheta, kPoseTheta)));
      }
      const RidgePrediction ridges = PredictRidges(solver.shape(), theta, t_predicted, s_ref, sigma,
                                                   options.search_margin_mm);
      detect(k, *v, &ridges, true);
    }
    if (!detected[k]) {
      f.filter = filter.Coast(reading.time_s).status;
      f.mahalanobis2 = kNaN;
      assign_partial(k, theta, t_predicted);
      continue;
    }
    PoseVector z;
    z.head<3>() = reference + (f.solve.t - reading.t) * z_A;
    ShaftAngles(z_A, z(kPosePhi), z(kPosePsi));
    z(kPoseTheta) = f.roll_offset;
    double d2 = kNaN;
    bool outlier = false;
    if (prediction) {
      const PoseVector nu = PoseDifference(z, prediction->pose);
      d2 = nu.dot(prediction->innovation_covariance.ldlt().solve(nu));
      outlier = !(d2 <= to.filter.innovation_gate);
    }
    outlier = outlier || !on_track(f, *anchor, anchor_t + reading.t);
    f.mahalanobis2 = d2;
    if (outlier) {
      std::ostringstream m;
      m << "frame " << k << ": roll " << f.solve.theta << " rad, t " << f.solve.t
        << " mm is off the turn's track (roll - encoder " << f.roll_offset << " rad, the turn's " << *anchor
        << " rad; t - reading " << f.solve.t - reading.t << " mm, the turn's " << anchor_t
        << " mm): a ridge combination one spacing off, or speckle; not fused";
      f.status = TurnFrameStatus::kJump;
      f.detail = m.str();
      f.filter = filter.Coast(reading.time_s).status;
      assign_partial(k, theta, t_predicted);
      continue;
    }
    f.filter = filter.Update(reading.time_s, z).status;
    f.status = TurnFrameStatus::kUsed;
    f.detail.clear();
  }

  // 4. The reference: the used frames' refined axes averaged (the
  // refinement moves PCA's axis from the echoing top of the shaft to its
  // centre; their mean is steadier than any one), and every used frame's
  // ridges measured along it from its y = 0 crossing.
  std::vector<std::optional<Line3>> used_axes(n_frames);
  for (std::size_t k = 0; k < n_frames; ++k)
    if (track.frames[k].status == TurnFrameStatus::kUsed) used_axes[k] = detected[k]->refined;
  std::vector<bool> refined_inlier;
  if (const std::optional<Line3> refined = ConsensusAxis(used_axes, options, refined_inlier)) {
    if (const std::optional<ShaftFrame> f = ShaftFrameFromAxis(*grid, *refined, geometry.apex)) track.axis = *f;
  }
  const double s_final = CrossingOfPlaneY0(track.axis);
  track.measured_where = ShaftLocation(track.axis.AxisPoint(s_final), track.axis.z_axis());
  const Eigen::Vector3d final_reference = track.axis.AxisPoint(s_final), final_z = track.axis.z_axis();
  for (std::size_t k = 0; k < n_frames; ++k) {
    TurnFrame& f = track.frames[k];
    if (partial[k]) {
      f.l.resize(n);
      for (int i = 0; i < n; ++i) f.l(i) = final_z.dot(partial[k]->col(i) - final_reference);
      track.recording.samples[k].l = f.l;  // NaN where not seen
      continue;
    }
    if (!detected[k]) continue;
    const AxisDetection& d = *detected[k];
    for (int i = 0; i < n; ++i) f.l(i) = final_z.dot(d.points.col(i) - final_reference);
    f.solve = solver.Solve(f.l);
    f.roll_offset = AngleDifference(f.solve.theta, readings[k].encoder_theta);
    if (f.status == TurnFrameStatus::kUsed) track.recording.samples[k].l = f.l;
  }
  return track;
}

}  // namespace calbench
