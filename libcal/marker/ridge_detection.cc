#include "libcal/marker/ridge_detection.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <optional>
#include <stdexcept>

#include "libcal/geometry/fit.h"

namespace calbench {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// How far under the edge the surface echo's maximum is searched: the
// echo's half width (axial PSF ~0.6 mm FWHM) and more.
constexpr double kPeakSearchMm = 1.2;

// The slice through the axis toward the probe, sampled from the volume.
// lateral: the slice's offset along x_A (0: through the axis).
RidgeSlice SampleSlice(const Volume& volume, const ShaftFrame& frame, double s_begin, double s_end,
                       const RidgeDetectionOptions& options, double lateral = 0) {
  RidgeSlice slice;
  slice.pixel_mm = options.pixel_mm;
  slice.s0 = s_begin;
  slice.v0 = -options.below_axis_mm;
  slice.columns = std::max(0, int(std::floor((s_end - s_begin) / options.pixel_mm + 1e-9)) + 1);
  slice.rows = int(std::floor((options.above_axis_mm + options.below_axis_mm) / options.pixel_mm)) + 1;
  slice.pixels.assign(std::size_t(slice.columns) * std::size_t(slice.rows), 0.f);
  const Eigen::Vector3d up = frame.y_axis();  // toward the probe
  const Eigen::Vector3d along = frame.z_axis();
  for (int r = 0; r < slice.rows; ++r) {
    const Eigen::Vector3d row_origin = frame.origin() + slice.RowV(r) * up + lateral * frame.x_axis();
    for (int c = 0; c < slice.columns; ++c) {
      const Eigen::Vector3d p = row_origin + slice.ColumnS(c) * along;
      if (volume.Contains(p)) slice.pixels[std::size_t(r * slice.columns + c)] = volume.Sample(p);
    }
  }
  return slice;
}

// Separable Gaussian smoothing in place (edges clamped).
void Smooth(RidgeSlice& slice, double sigma_mm) {
  const double sigma = sigma_mm / slice.pixel_mm;
  if (!(sigma > 0.3)) return;
  const int radius = int(std::ceil(3 * sigma));
  std::vector<double> kernel(std::size_t(2 * radius + 1));
  double sum = 0;
  for (int k = -radius; k <= radius; ++k) sum += kernel[std::size_t(k + radius)] = std::exp(-0.5 * k * k / (sigma * sigma));
  for (double& k : kernel) k /= sum;
  const int W = slice.columns, H = slice.rows;
  std::vector<float> tmp(slice.pixels.size());
  for (int r = 0; r < H; ++r) {
    for (int c = 0; c < W; ++c) {
      double v = 0;
      for (int k = -radius; k <= radius; ++k) {
        v += kernel[std::size_t(k + radius)] * slice.pixels[std::size_t(r * W + std::clamp(c + k, 0, W - 1))];
      }
      tmp[std::size_t(r * W + c)] = float(v);
    }
  }
  for (int r = 0; r < H; ++r) {
    for (int c = 0; c < W; ++c) {
      double v = 0;
      for (int k = -radius; k <= radius; ++k) {
        v += kernel[std::size_t(k + radius)] * tmp[std::size_t(std::clamp(r + k, 0, H - 1) * W + c)];
      }
      slice.pixels[std::size_t(r * W + c)] = float(v);
    }
  }
}

// Per column the sub-pixel row of the highest gradient toward the axis
// (grey level rising as v decreases), as v in mm; NaN below the threshold.
void SurfaceContour(RidgeSlice& slice, double min_gradient) {
  const int W = slice.columns, H = slice.rows;
  const int peak_rows = int(std::ceil(kPeakSearchMm / slice.pixel_mm));
  slice.contour.assign(std::size_t(W), kNaN);
  slice.peak.assign(std::size_t(W), kNaN);
  const auto pixel = [&](int r, int c) { return double(slice.pixels[std::size_t(r * W + c)]); };
  for (int c = 0; c < W; ++c) {
    int best = -1;
    double best_g = min_gradient * slice.pixel_mm * 2;  // per two pixels
    for (int r = 1; r + 1 < H; ++r) {
      const double g = pixel(r - 1, c) - pixel(r + 1, c);
      if (g > best_g) {
        best_g = g;
        best = r;
      }
    }
    if (best < 0) continue;
    double offset = 0;
    if (best > 1 && best + 2 < H) {
      const double gm = pixel(best - 2, c) - pixel(best, c), gp = pixel(best, c) - pixel(best + 2, c);
      const double denom = gm - 2 * best_g + gp;
      if (denom < 0) offset = std::clamp(0.5 * (gm - gp) / denom, -0.5, 0.5);
    }
    slice.contour[std::size_t(c)] = slice.RowV(0) + (best + offset) * slice.pixel_mm;
    // The echo's maximum under the edge (toward the axis, lower rows).
    int top = best;
    for (int r = std::max(0, best - peak_rows); r < best; ++r) {
      if (pixel(r, c) > pixel(top, c)) top = r;
    }
    double peak_offset = 0;
    if (top > 0 && top + 1 < H) {
      const double a = pixel(top - 1, c), v = pixel(top, c), b = pixel(top + 1, c);
      if (a - 2 * v + b < 0) peak_offset = std::clamp(0.5 * (a - b) / (a - 2 * v + b), -0.5, 0.5);
    }
    slice.peak[std::size_t(c)] = slice.RowV(0) + (top + peak_offset) * slice.pixel_mm;
  }
}

// Normalised correlation of the ridge kernel with the slice along the
// surface line. Both the kernel and each window have their along-axis mean
// removed row by row, so the sleeve's edge (the same in every column)
// does not correlate; only structure along the axis does.
void RidgeLikelihood(RidgeSlice& slice, const GraphLine2& surface, const RidgeDetectionOptions& options) {
  const int W = slice.columns, H = slice.rows;
  const double px = slice.pixel_mm;
  const double sigma_s = options.ridge_width_mm / 2.355;  // the width is a FWHM
  const double h = options.ridge_height_mm;
  const double sigma_v = std::max(0.5 * h, options.smoothing_sigma_mm);
  const int half_c = std::max(2, int(std::ceil(1.5 * options.ridge_width_mm / px)));
  const int row_lo = -std::max(1, int(std::ceil(h / px))), row_hi = std::max(2, int(std::ceil((h + 2 * sigma_v) / px)));
  const int kc = 2 * half_c + 1, kr = row_hi - row_lo + 1;
  std::vector<double> kernel(std::size_t(kc * kr));
  for (int i = 0; i < kr; ++i) {
    const double dv = (row_lo + i) * px;
    const double b = std::exp(-0.5 * std::pow((dv - 0.5 * h) / sigma_v, 2));
    double mean = 0;
    for (int j = 0; j < kc; ++j) mean += kernel[std::size_t(i * kc + j)] = b * std::exp(-0.5 * std::pow((j - half_c) * px / sigma_s, 2));
    mean /= kc;
    for (int j = 0; j < kc; ++j) kernel[std::size_t(i * kc + j)] -= mean;
  }
  double kernel_norm = 0;
  for (double k : kernel) kernel_norm += k * k;
  kernel_norm = std::sqrt(kernel_norm);

  slice.likelihood.assign(std::size_t(W), kNaN);
  slice.response.assign(std::size_t(W), kNaN);
  std::vector<double> window(std::size_t(kc * kr));
  for (int c = half_c; c + half_c < W; ++c) {
    const int r0 = int(std::lround((surface(slice.ColumnS(c)) - slice.v0) / px));
    if (r0 + row_lo < 0 || r0 + row_hi >= H) continue;
    double dot = 0, norm = 0;
    for (int i = 0; i < kr; ++i) {
      const float* row = slice.pixels.data() + std::size_t((r0 + row_lo + i) * W + c - half_c);
      double mean = 0;
      for (int j = 0; j < kc; ++j) mean += row[j];
      mean /= kc;
      for (int j = 0; j < kc; ++j) {
        const double w = row[j] - mean;
        dot += w * kernel[std::size_t(i * kc + j)];
        norm += w * w;
      }
    }
    slice.likelihood[std::size_t(c)] = norm > 0 ? dot / (std::sqrt(norm) * kernel_norm) : 0;
    slice.response[std::size_t(c)] = dot / kernel_norm;
  }
}

// Local maxima of the likelihood at least a ridge width apart, the best
// max_candidates of them, in order along the shaft.
std::vector<RidgeCandidate> Candidates(const RidgeSlice& slice, const GraphLine2& surface,
                                       const RidgeDetectionOptions& options, int n, double s_begin, double s_end) {
  const int W = slice.columns;
  const int reach = std::max(1, int(std::lround(0.5 * options.ridge_width_mm / slice.pixel_mm)));
  const auto L = [&](int c) { return c >= 0 && c < W ? slice.likelihood[std::size_t(c)] : kNaN; };
  std::vector<RidgeCandidate> found;
  for (int c = 0; c < W; ++c) {
    const double v = L(c);
    if (!(v >= options.min_correlation)) continue;
    bool peak = true;
    for (int k = -reach; k <= reach && peak; ++k) {
      const double u = L(c + k);
      if (k != 0 && (u > v || (u == v && k < 0))) peak = false;
    }
    if (!peak) continue;
    double offset = 0;
    const double a = L(c - 1), b = L(c + 1);
    if (std::isfinite(a) && std::isfinite(b) && a - 2 * v + b < 0) {
      offset = std::clamp(0.5 * (a - b) / (a - 2 * v + b), -0.5, 0.5);
    }
    RidgeCandidate candidate;
    candidate.l = slice.ColumnS(c) + offset * slice.pixel_mm;
    candidate.correlation = v;
    const double contour = slice.contour[std::size_t(c)];
    candidate.height = std::isfinite(contour) ? contour - surface(slice.ColumnS(c)) : 0;
    if (candidate.height >= options.min_height_mm && candidate.l >= s_begin && candidate.l <= s_end) {
      found.push_back(candidate);
    }
  }
  std::sort(found.begin(), found.end(),
            [](const RidgeCandidate& a, const RidgeCandidate& b) { return a.correlation > b.correlation; });
  if (int(found.size()) > std::max(options.max_candidates, n)) {
    found.resize(std::size_t(std::max(options.max_candidates, n)));
  }
  std::sort(found.begin(), found.end(), [](const RidgeCandidate& a, const RidgeCandidate& b) { return a.l < b.l; });
  return found;
}

// The range of each consecutive spacing and of the span over the turn.
struct SpacingRange {
  std::vector<double> lo, hi;  // n - 1 consecutive spacings
  double span_lo = 0, span_hi = 0;
};

SpacingRange ShapeSpacings(const MarkerShape& shape) {
  const int n = shape.ridges();
  SpacingRange range;
  range.lo.assign(std::size_t(n - 1), std::numeric_limits<double>::infinity());
  range.hi.assign(std::size_t(n - 1), -std::numeric_limits<double>::infinity());
  range.span_lo = std::numeric_limits<double>::infinity();
  range.span_hi = -range.span_lo;
  const auto add = [&](const Eigen::VectorXd& f) {
    for (int i = 0; i + 1 < n; ++i) {
      range.lo[std::size_t(i)] = std::min(range.lo[std::size_t(i)], f[i + 1] - f[i]);
      range.hi[std::size_t(i)] = std::max(range.hi[std::size_t(i)], f[i + 1] - f[i]);
    }
    range.span_lo = std::min(range.span_lo, f[n - 1] - f[0]);
    range.span_hi = std::max(range.span_hi, f[n - 1] - f[0]);
  };
  constexpr int kSamples = 720;
  for (int k = 0; k < kSamples; ++k) add(shape.Value(2 * std::numbers::pi * k / kSamples));
  for (std::size_t p = 0; p < shape.pieces().size(); ++p) {
    add(shape.PieceValue(int(p), shape.pieces()[p].end));  // the end of a piece before a jump
  }
  return range;
}

struct Search {
  const std::vector<RidgeCandidate>& candidates;
  const SpacingRange& range;
  const PoseSolver& solver;
  const RidgeDetectionOptions& options;
  const RidgePrediction* prediction;
  int n;
  std::vector<int> pick;
  int combinations = 0;
  double best_weight = -std::numeric_limits<double>::infinity();
  std::vector<int> best;
  PoseSolution best_pose;

  // Every increasing n-subset whose spacings the shape allows.
  void Extend(int from) {
    const int k = int(pick.size());
    if (k == n) {
      Score();
      return;
    }
    const double tol = options.spacing_tolerance_mm;
    for (int c = from; c < int(candidates.size()) - (n - k - 1); ++c) {
      if (k > 0) {
        const double gap = candidates[std::size_t(c)].l - candidates[std::size_t(pick.back())].l;
        if (gap < range.lo[std::size_t(k - 1)] - tol) continue;
        if (gap > range.hi[std::size_t(k - 1)] + tol) break;  // sorted: later ones are farther
        const double span = candidates[std::size_t(c)].l - candidates[std::size_t(pick.front())].l;
        if (span > range.span_hi + tol) break;
      }
      pick.push_back(c);
      Extend(c + 1);
      pick.pop_back();
    }
  }

  void Score() {
    const double span = candidates[std::size_t(pick.back())].l - candidates[std::size_t(pick.front())].l;
    if (span < range.span_lo - options.spacing_tolerance_mm) return;
    ++combinations;
    Eigen::VectorXd l(n);
    double weight = 0;
    for (int i = 0; i < n; ++i) {
      const RidgeCandidate& c = candidates[std::size_t(pick[std::size_t(i)])];
      l[i] = c.l;
      weight += c.correlation + options.height_weight * c.height;
    }
    if (prediction) weight -= 0.5 * ((l - prediction->l) / prediction->sigma_mm).squaredNorm();
    const PoseSolution pose = solver.Solve(l);
    if (pose.residual > options.max_residual_mm) return;
    weight -= 0.5 * std::pow(pose.residual / options.residual_sigma_mm, 2);
    if (weight > best_weight) {
      best_weight = weight;
      best = pick;
      best_pose = pose;
    }
  }
};


// The surface line's inlier band: half a ridge height (the ridges' contour
// is above the line).
double SurfaceBand(const RidgeDetectionOptions& options) {
  return std::max(0.5 * options.ridge_height_mm, 0.5 * options.pixel_mm);
}

// The slice, smoothed, its contour and the surface line through it; false
// (with the reason) when too few columns show a surface on one line.
bool MeasureSurface(const Volume& volume, const ShaftFrame& frame, double s_begin, double s_end,
                    const RidgeDetectionOptions& options, int min_columns, RidgeSlice& slice,
                    GraphLine2& surface, std::string& reason) {
  slice = SampleSlice(volume, frame, s_begin, s_end, options);
  Smooth(slice, options.smoothing_sigma_mm);
  SurfaceContour(slice, options.min_edge_gradient);
  std::vector<Eigen::Vector2d> edge;
  for (int c = 0; c < slice.columns; ++c) {
    if (std::isfinite(slice.contour[std::size_t(c)])) edge.emplace_back(slice.ColumnS(c), slice.contour[std::size_t(c)]);
  }
  RansacOptions ransac;
  ransac.max_error = SurfaceBand(options);
  ransac.max_num_trials = 200;
  const RansacReport<GraphLineEstimator> line = FitGraphLineRansac(edge, ransac);
  if (!line.success || int(line.num_inliers) < min_columns) {
    reason = fmt::format("{} of {} slice columns have a surface edge ({} on one line), fewer than {}", edge.size(),
                         slice.columns, line.num_inliers, min_columns);
    return false;
  }
  surface = line.model;
  slice.surface_v = surface(slice.ColumnS(slice.columns / 2));
  slice.surface_slope = surface.slope;
  return true;
}

// Frame A with its axis moved, in the slice's plane, to radius below the
// line through the surface echo's peaks. nullopt when the peaks give no
// line or the moved axis leaves the volume.
std::optional<ShaftFrame> RefinedFrame(const Volume& volume, const ShaftFrame& frame, const RidgeSlice& slice,
                                       const GraphLine2& surface, double band, double radius, double& shift) {
  // Only the columns whose edge is on the surface line: a ridge's echo
  // would pull the peak line up where it is.
  std::vector<Eigen::Vector2d> peaks;
  for (int c = 0; c < slice.columns; ++c) {
    const double s = slice.ColumnS(c);
    if (std::isfinite(slice.peak[std::size_t(c)]) && std::abs(slice.contour[std::size_t(c)] - surface(s)) <= band) {
      peaks.emplace_back(s, slice.peak[std::size_t(c)]);
    }
  }
  RansacOptions ransac;
  // A tight band: the sleeve's echo (0.2 mm outside the steel's) and the
  // ridges' must not tilt the line; it follows the dominant surface.
  ransac.max_error = 0.1;
  ransac.max_num_trials = 200;
  const RansacReport<GraphLineEstimator> line = FitGraphLineRansac(peaks, ransac);
  if (!line.success) return std::nullopt;
  const double s_mid = slice.ColumnS(slice.columns / 2);
  shift = line.model(s_mid) - radius;
  Line3 axis;
  axis.point = frame.AxisPoint(s_mid) + shift * frame.y_axis();
  axis.direction = (frame.z_axis() + line.model.slope * frame.y_axis()).normalized();
  // Any point of the plane on the +y_A side orients y_A as the apex does
  // (the moved axis stays in the plane of the apex and the old one).
  return ShaftFrameFromAxis(volume, axis, frame.origin() + 1e3 * frame.y_axis());
}

// The chosen ridges measured again along their own curves. A ridge is a
// tube following the shape around the shaft, so it echoes beside the top
// line too: in the parallel slice at x_A = d it crosses at f_i(theta +
// asin(d / r)) + t (r: the radius the slice's surface lies at). The
// kernel's response there, shifted by that offset, adds up with the
// central slice's at the ridge's position; the speckle, which decorrelates
// over a lateral PSF width, partly averages out. Symmetric offsets +-d make
// the sum insensitive to a small error in theta (the offsets' first-order
// error cancels). A slice where the shape jumps between theta and the
// offset angle is left out for that ridge.
void RefineAlongRidges(const Volume& volume, const ShaftFrame& frame, const RidgeSlice& slice,
                       const GraphLine2& surface, const MarkerShape& shape, double theta,
                       const RidgeDetectionOptions& options, Eigen::VectorXd& l) {
  const int sides = options.lateral_slices;
  const double step = options.lateral_step_mm;
  if (sides <= 0 || !(step > 0)) return;
  const double r = std::max(slice.surface_v, 1.0);
  const Eigen::VectorXd f0 = shape.Value(theta), df = shape.Derivative(theta);
  const double px = slice.pixel_mm;
  const int reach = std::max(2, int(std::lround(options.ridge_width_mm / px)));
  const auto interpolate = [](const RidgeSlice& sl, double s) {
    const double x = (s - sl.s0) / sl.pixel_mm;
    const int c = int(std::floor(x));
    if (c < 0 || c + 1 >= sl.columns) return kNaN;
    const double w = x - c;
    return (1 - w) * sl.response[std::size_t(c)] + w * sl.response[std::size_t(c + 1)];
  };
  struct Lateral {
    RidgeSlice slice;
    Eigen::VectorXd offset;  // per ridge, NaN: left out
  };
  std::vector<Lateral> laterals;
  const double margin = options.ridge_width_mm + 4;
  const double s_lo = std::max(slice.s0, l.minCoeff() - margin);
  const double s_hi = std::min(slice.ColumnS(slice.columns - 1), l.maxCoeff() + margin);
  for (int k = -sides; k <= sides; ++k) {
    const double d = k * step;
    if (k == 0 || std::abs(d) >= 0.9 * r) continue;
    const double angle = std::asin(d / r);
    Lateral lat;
    lat.slice = SampleSlice(volume, frame, s_lo, s_hi, options, d);
    Smooth(lat.slice, options.smoothing_sigma_mm);
    GraphLine2 line = surface;
    line.intercept -= r - std::sqrt(r * r - d * d);  // the cylinder's surface there
    RidgeLikelihood(lat.slice, line, options);
    lat.offset = shape.Value(theta + angle) - f0;
    for (int i = 0; i < l.size(); ++i) {
      if (std::abs(lat.offset[i] - df[i] * angle) > 0.5) lat.offset[i] = kNaN;  // a jump between
    }
    laterals.push_back(std::move(lat));
  }
  for (int i = 0; i < l.size(); ++i) {
    const int c0 = int(std::lround((l[i] - slice.s0) / px));
    std::vector<double> sum(std::size_t(2 * reach + 1), kNaN);
    for (int j = -reach; j <= reach; ++j) {
      const int c = c0 + j;
      if (c < 0 || c >= slice.columns || !std::isfinite(slice.response[std::size_t(c)])) continue;
      double total = slice.response[std::size_t(c)];
      for (const Lateral& lat : laterals) {
        if (!std::isfinite(lat.offset[i])) continue;
        const double v = interpolate(lat.slice, slice.ColumnS(c) + lat.offset[i]);
        if (std::isfinite(v)) total += v;
      }
      sum[std::size_t(j + reach)] = total;
    }
    int best = -1;
    for (int j = 1; j < 2 * reach; ++j) {
      if (std::isfinite(sum[std::size_t(j)]) && (best < 0 || sum[std::size_t(j)] > sum[std::size_t(best)])) best = j;
    }
    if (best < 0) continue;
    const double a = sum[std::size_t(best - 1)], v = sum[std::size_t(best)], b = sum[std::size_t(best + 1)];
    if (!std::isfinite(a) || !std::isfinite(b) || !(v >= a && v >= b)) continue;  // no maximum inside
    const double offset = a - 2 * v + b < 0 ? std::clamp(0.5 * (a - b) / (a - 2 * v + b), -0.5, 0.5) : 0;
    l[i] = slice.ColumnS(c0 + best - reach) + offset * px;
  }
}

}  // namespace

const char* RidgeStatusName(RidgeStatus status) {
  switch (status) {
    case RidgeStatus::kOk: return "ok";
    case RidgeStatus::kInvalidVolume: return "invalid volume";
    case RidgeStatus::kSliceOutsideVolume: return "slice outside the volume";
    case RidgeStatus::kNoSurface: return "no shaft surface";
    case RidgeStatus::kTooFewRidges: return "too few ridges";
    case RidgeStatus::kNoValidCombination: return "no ridge combination fits the shape";
  }
  return "?";
}

RidgeDetection DetectRidges(const Volume& volume, const ShaftFrame& frame, const PoseSolver& solver,
                            const RidgeDetectionOptions& options, const RidgePrediction* prediction) {
  const int n = solver.shape().ridges();
  if (prediction && prediction->l.size() != n) {
    throw std::invalid_argument(fmt::format("DetectRidges: prediction has {} ridges, the shape {}",
                                            prediction->l.size(), n));
  }
  RidgeDetection result;
  try {
    CheckVolume(volume, "DetectRidges");
  } catch (const VolumeError& e) {
    result.status = RidgeStatus::kInvalidVolume;
    result.reason = e.what();
    return result;
  }
  // The columns: the axis inside the volume, or the predicted marker.
  double s_begin = 0, s_end = std::min(frame.length_in_volume, options.max_slice_length_mm);
  if (prediction) {
    s_begin = std::max(s_begin, prediction->l.minCoeff() - prediction->search_margin_mm);
    s_end = std::min(frame.length_in_volume, prediction->l.maxCoeff() + prediction->search_margin_mm);
    s_end = std::min(s_end, s_begin + options.max_slice_length_mm);
  }
  const SpacingRange range = ShapeSpacings(solver.shape());
  if (!(s_end - s_begin >= range.span_lo + options.ridge_width_mm)) {
    result.status = RidgeStatus::kSliceOutsideVolume;
    result.reason = fmt::format("{:.1f} mm of the shaft axis in the search range, less than the marker's {:.1f} mm",
                                std::max(0.0, s_end - s_begin), range.span_lo);
    return result;
  }
  const int min_columns = int(std::ceil(range.span_lo / options.pixel_mm / 2));
  // The surface line is fitted along all the axis in view (the most
  // support; under a prediction the ridges may fill much of the search
  // range), the candidates then kept in the search range.
  result.frame = frame;
  GraphLine2 surface;
  const auto measure = [&]() {
    const double full_end = std::min(result.frame.length_in_volume, options.max_slice_length_mm);
    return MeasureSurface(volume, result.frame, 0, full_end, options, min_columns, result.slice, surface,
                          result.reason);
  };
  if (!measure()) {
    result.status = RidgeStatus::kNoSurface;
    return result;
  }
  if (std::isfinite(options.surface_radius_mm)) {
    // Move the axis under the surface echo's peak line, in the slice's plane.
    const std::optional<ShaftFrame> refined =
        RefinedFrame(volume, frame, result.slice, surface, SurfaceBand(options), options.surface_radius_mm,
                     result.axis_shift_mm);
    if (refined) {
      result.frame = *refined;
      if (!measure()) {
        result.status = RidgeStatus::kNoSurface;
        return result;
      }
    }
  }
  RidgeSlice& slice = result.slice;
  RidgeLikelihood(slice, surface, options);
  result.candidates = Candidates(slice, surface, options, n, s_begin, s_end);
  if (int(result.candidates.size()) < n) {
    result.status = RidgeStatus::kTooFewRidges;
    result.reason = fmt::format("{} ridge candidates (kernel correlation >= {}, height >= {} mm) on {:.1f} mm of "
                                "shaft, the shape has {} ridges",
                                result.candidates.size(), options.min_correlation, options.min_height_mm,
                                s_end - s_begin, n);
    return result;
  }

  Search search{result.candidates, range, solver, options, prediction, n, {}, 0, 0, {}, {}};
  search.best_weight = -std::numeric_limits<double>::infinity();
  search.Extend(0);
  result.combinations = search.combinations;
  if (search.best.empty()) {
    result.status = RidgeStatus::kNoValidCombination;
    result.reason = fmt::format("none of the {}-ridge combinations of {} candidates is spaced as the shape allows "
                                "(spacing tolerance {} mm) and fits it within {} mm ({} passed the spacing)",
                                n, result.candidates.size(), options.spacing_tolerance_mm, options.max_residual_mm,
                                search.combinations);
    return result;
  }
  result.l.resize(n);
  for (int i = 0; i < n; ++i) result.l[i] = result.candidates[std::size_t(search.best[std::size_t(i)])].l;
  result.pose = search.best_pose;
  if (options.lateral_slices > 0) {
    RefineAlongRidges(volume, result.frame, slice, surface, solver.shape(), result.pose.theta, options, result.l);
    result.pose = solver.Solve(result.l);
  }
  result.ambiguous = result.pose.Ambiguous(options.ambiguity_q_mm);
  result.weight = search.best_weight;
  result.status = RidgeStatus::kOk;
  return result;
}

}  // namespace calbench
