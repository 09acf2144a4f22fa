#include "libcal/marker/shape_calibration.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <numbers>
#include <sstream>

namespace calbench {
namespace {

constexpr double kTwoPi = 2 * std::numbers::pi;
// Two locations closer than this (mm, with w |delta phi|) are the same.
constexpr double kSameLocation = 1e-9;
// Interleaved folds when a location has fewer than two full turns.
constexpr int kSampleFolds = 5;
// Each fitted coefficient needs this many training samples.
constexpr int kSamplesPerCoefficient = 3;
// Huber's tuning constant (95 % efficiency for Gaussian noise).
constexpr double kHuberK = 1.345;
// Huber fits, each with the scale of the one before.
constexpr int kScaleRounds = 5;

std::string Describe(const MarkerLocation& w) {
  std::ostringstream s;
  s << "(x = " << w.x << " mm, z = " << w.z << " mm, phi = " << w.phi * 180 / std::numbers::pi << " deg)";
  return s.str();
}

// One series to fit: samples (theta, value) and the CV fold of each.
struct Channel {
  std::vector<double> theta, value;
  std::vector<int> fold;
};

struct SeriesFit {
  std::vector<RidgeCurve> curves;  // one per channel
  int order = 0;
  double cv_rms = 0;
};

void BasisRow(double theta, int order, Eigen::Ref<Eigen::RowVectorXd, 0, Eigen::InnerStride<>> row) {
  row(0) = 1;
  for (int k = 1; k <= order; ++k) {
    row(2 * k - 1) = std::cos(k * theta);
    row(2 * k) = std::sin(k * theta);
  }
}

// Least squares on 1, cos k theta, sin k theta over the samples with
// keep(j); the coefficients in basis order.
template <typename Keep>
Eigen::VectorXd FitCoefficients(const Channel& c, int order, Keep keep) {
  Eigen::Index count = 0;
  for (std::size_t j = 0; j < c.theta.size(); ++j) count += keep(j) ? 1 : 0;
  Eigen::MatrixXd a(count, 2 * order + 1);
  Eigen::VectorXd b(a.rows());
  Eigen::Index r = 0;
  for (std::size_t j = 0; j < c.theta.size(); ++j) {
    if (!keep(j)) continue;
    BasisRow(c.theta[j], order, a.row(r));
    b(r++) = c.value[j];
  }
  return a.colPivHouseholderQr().solve(b);
}

double Evaluate(const Eigen::VectorXd& coefficients, double theta) {
  Eigen::RowVectorXd row(coefficients.size());
  BasisRow(theta, static_cast<int>(coefficients.size() - 1) / 2, row);
  return row.dot(coefficients);
}

RidgeCurve ToCurve(const Eigen::VectorXd& coefficients) {
  RidgeCurve curve;
  curve.poly = {coefficients(0)};
  for (Eigen::Index k = 1; 2 * k < coefficients.size() + 1; ++k) {
    curve.cos.push_back(coefficients(2 * k - 1));
    curve.sin.push_back(coefficients(2 * k));
  }
  return curve;
}

// The largest order every training fold of every channel can carry.
int OrderCap(const std::vector<Channel>& channels, int folds) {
  int cap = std::numeric_limits<int>::max();
  for (const Channel& c : channels) {
    for (int f = 0; f < folds; ++f) {
      const auto training = std::count_if(c.fold.begin(), c.fold.end(), [f](int g) { return g != f; });
      cap = std::min(cap, static_cast<int>((training / kSamplesPerCoefficient - 1) / 2));
    }
  }
  return cap;
}

// One order for all channels, chosen by K-fold CV with the
// one-standard-error rule, then fitted on all samples.
SeriesFit FitByCrossValidation(const std::vector<Channel>& channels, int folds, int min_order, int max_order) {
  struct Score {
    double mean = 0, standard_error = 0;
  };
  std::vector<Score> scores;
  for (int order = min_order; order <= max_order; ++order) {
    double sum = 0, sum2 = 0, count = 0;
    for (const Channel& c : channels) {
      for (int f = 0; f < folds; ++f) {
        const Eigen::VectorXd coefficients = FitCoefficients(c, order, [&](std::size_t j) { return c.fold[j] != f; });
        for (std::size_t j = 0; j < c.theta.size(); ++j) {
          if (c.fold[j] != f) continue;
          const double e2 = std::pow(c.value[j] - Evaluate(coefficients, c.theta[j]), 2);
          sum += e2, sum2 += e2 * e2, count += 1;
        }
      }
    }
    const double mean = sum / count;
    scores.push_back({mean, std::sqrt(std::max(0.0, sum2 / count - mean * mean) / count)});
  }
  const auto best = std::min_element(scores.begin(), scores.end(),
                                     [](const Score& a, const Score& b) { return a.mean < b.mean; });
  std::size_t chosen = 0;
  while (scores[chosen].mean > best->mean + best->standard_error) ++chosen;
  SeriesFit fit;
  fit.order = min_order + static_cast<int>(chosen);
  fit.cv_rms = std::sqrt(scores[chosen].mean);
  for (const Channel& c : channels) {
    fit.curves.push_back(ToCurve(FitCoefficients(c, fit.order, [](std::size_t) { return true; })));
  }
  return fit;
}

// CV folds from the unwrapped encoder angle; throws below one full turn.
std::vector<int> TurnFolds(const LocationRecording& r, int index, int& folds) {
  std::vector<double> unwrapped(r.samples.size());
  double lo = 0, hi = 0;
  for (std::size_t j = 0; j < r.samples.size(); ++j) {
    unwrapped[j] = j == 0 ? 0 : unwrapped[j - 1] + AngleDifference(r.samples[j].theta, r.samples[j - 1].theta);
    lo = std::min(lo, unwrapped[j]), hi = std::max(hi, unwrapped[j]);
  }
  const double turns = (hi - lo) / kTwoPi;
  if (!(turns >= 1)) {
    std::ostringstream s;
    s << std::setprecision(2) << "the encoder covers " << turns << " turn(s) over " << r.samples.size()
      << " samples; a calibration recording needs at least one full turn (2 or more recommended)";
    throw ShapeCalibrationError(index, r.where, s.str());
  }
  const int full_turns = static_cast<int>(std::floor(turns));
  std::vector<int> fold(r.samples.size());
  for (std::size_t j = 0; j < fold.size(); ++j) {
    fold[j] = full_turns >= 2 ? std::min(full_turns - 1, static_cast<int>(std::abs(unwrapped[j]) / kTwoPi))
                              : static_cast<int>(j % kSampleFolds);
  }
  folds = full_turns >= 2 ? full_turns : kSampleFolds;
  return fold;
}

std::vector<Channel> RidgeResiduals(const MarkerShape& nominal, const LocationRecording& r, int index,
                                    const std::vector<int>& fold, int min_samples) {
  const int n = nominal.ridges();
  std::vector<Channel> channels(static_cast<std::size_t>(n));
  for (std::size_t j = 0; j < r.samples.size(); ++j) {
    const RidgeSample& s = r.samples[j];
    if (s.l.size() != n) {
      std::ostringstream m;
      m << "sample " << j << " has " << s.l.size() << " ridge positions, the shape " << nominal.name() << " has "
        << n << " ridges (a ridge not detected in a frame is NaN)";
      throw ShapeCalibrationError(index, r.where, m.str());
    }
    const Eigen::VectorXd f = nominal.Value(s.theta);
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(s.l(i))) continue;
      Channel& c = channels[static_cast<std::size_t>(i)];
      c.theta.push_back(s.theta);
      c.value.push_back(s.l(i) - s.t - f(i));
      c.fold.push_back(fold[j]);
    }
  }
  for (int i = 0; i < n; ++i) {
    const std::size_t count = channels[static_cast<std::size_t>(i)].theta.size();
    if (count < static_cast<std::size_t>(min_samples)) {
      std::ostringstream m;
      m << "ridge " << i << " is detected in only " << count << " of " << r.samples.size() << " samples (at least "
        << min_samples << " needed)";
      throw ShapeCalibrationError(index, r.where, m.str());
    }
  }
  return channels;
}

SeriesFit FitChannels(const std::vector<Channel>& channels, int folds, const ShapeCalibrationOptions& options,
                      int index, const MarkerLocation& where) {
  const int max_order = std::min(options.max_order, OrderCap(channels, folds));
  if (max_order < options.min_order) {
    throw ShapeCalibrationError(index, where,
                                "too few samples per turn to fit order " + std::to_string(options.min_order));
  }
  return FitByCrossValidation(channels, folds, options.min_order, max_order);
}

// The part common to every ridge and constant over theta is the unknown
// offset of the location along the shaft.
void RemoveShaftOffset(std::vector<RidgeCurve>& ridges) {
  double mean = 0;
  for (const RidgeCurve& c : ridges) mean += c.poly[0];
  mean /= static_cast<double>(ridges.size());
  for (RidgeCurve& c : ridges) c.poly[0] -= mean;
}

// With one shaft offset for all locations (shared_shaft_offset): the mean
// over the locations of the part common to every ridge and constant over
// theta, in method 1's ridges and method 2's t error, is that offset.
void RemoveSharedShaftOffset(std::vector<LocationCorrection>& corrections) {
  double ridges = 0, t = 0;
  for (const LocationCorrection& c : corrections) {
    for (const RidgeCurve& r : c.ridges) ridges += r.poly[0] / static_cast<double>(c.ridges.size());
    t += c.t_error.poly[0];
  }
  const double count = static_cast<double>(corrections.size());
  for (LocationCorrection& c : corrections) {
    for (RidgeCurve& r : c.ridges) r.poly[0] -= ridges / count;
    c.t_error.poly[0] -= t / count;
  }
}

void AddScaled(RidgeCurve& sum, const RidgeCurve& c, double weight) {
  const auto add = [weight](std::vector<double>& to, const std::vector<double>& from) {
    if (to.size() < from.size()) to.resize(from.size(), 0.0);
    for (std::size_t k = 0; k < from.size(); ++k) to[k] += weight * from[k];
  };
  add(sum.poly, c.poly);
  add(sum.cos, c.cos);
  add(sum.sin, c.sin);
}

// chi^2 with df degrees of freedom exceeded with probability 1e-3
// (Wilson-Hilferty; 16.5 for df = 3 against the exact 16.3).
double ChiSquareCut(int df) {
  const double a = 2.0 / (9.0 * df), z = 3.09;
  return df * std::pow(1 - a + z * std::sqrt(a), 3);
}

// Huber IRLS of one ridge's residual series (samples with finite values):
// the coefficients, weights recomputed from the current residuals.
Eigen::VectorXd HuberFit(const std::vector<double>& theta, const std::vector<double>& value, int order, double sigma,
                         int iterations) {
  const Eigen::Index m = static_cast<Eigen::Index>(theta.size());
  Eigen::MatrixXd a(m, 2 * order + 1);
  Eigen::VectorXd b(m), w = Eigen::VectorXd::Ones(m);
  for (Eigen::Index j = 0; j < m; ++j) BasisRow(theta[std::size_t(j)], order, a.row(j)), b(j) = value[std::size_t(j)];
  Eigen::VectorXd x;
  for (int it = 0; it < iterations; ++it) {
    x = (w.asDiagonal() * a).colPivHouseholderQr().solve(w.asDiagonal() * b);
    const Eigen::VectorXd r = (a * x - b) / sigma;
    for (Eigen::Index j = 0; j < m; ++j) w(j) = std::sqrt(std::min(1.0, kHuberK / std::max(std::abs(r(j)), 1e-12)));
  }
  return x;
}

// The frames a robust fit leaves far out: per ridge, l - t - f(theta) is
// fitted by Huber IRLS on the Fourier basis (order robust_order, or less
// when the ridge has few samples); a frame whose squared residuals sum,
// over the ridge noise, beyond chi^2 (df = its ridges seen) at 1e-3 is a
// wrong ridge combination (one spacing off: ~2 mm against ~0.1-0.2 mm) or
// speckle taken for a ridge. The ridge noise is options.ridge_noise_mm, or
// 1.4826 x the median absolute residual, re-estimated over kScaleRounds
// Huber fits (robust while under half the frames are wrong). Returns a copy with those frames' l all NaN.
LocationRecording RejectOutlierFrames(const MarkerShape& nominal, const LocationRecording& r,
                                      const ShapeCalibrationOptions& options, int& rejected, double& noise_mm) {
  const int n = nominal.ridges();
  const std::size_t m = r.samples.size();
  Eigen::MatrixXd residual = Eigen::MatrixXd::Constant(Eigen::Index(m), n, std::numeric_limits<double>::quiet_NaN());
  const std::size_t ridges = static_cast<std::size_t>(n);
  std::vector<std::vector<double>> theta(ridges), value(ridges);
  std::vector<std::vector<std::size_t>> sample(ridges);
  for (std::size_t j = 0; j < m; ++j) {
    const RidgeSample& s = r.samples[j];
    if (s.l.size() != n) continue;  // named by RidgeResiduals
    const Eigen::VectorXd f = nominal.Value(s.theta);
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(s.l(i))) continue;
      theta[std::size_t(i)].push_back(s.theta);
      value[std::size_t(i)].push_back(s.l(i) - s.t - f(i));
      sample[std::size_t(i)].push_back(j);
    }
  }
  // Least squares first, for the noise's first estimate; then Huber.
  auto residuals = [&](double sigma, int iterations) {
    std::vector<double> all;
    for (int i = 0; i < n; ++i) {
      const std::size_t count = theta[std::size_t(i)].size();
      const int order = std::min(options.robust_order, static_cast<int>((count / kSamplesPerCoefficient - 1) / 2));
      if (order < 0 || count == 0) continue;
      const Eigen::VectorXd x = HuberFit(theta[std::size_t(i)], value[std::size_t(i)], order, sigma, iterations);
      for (std::size_t q = 0; q < count; ++q) {
        const double e = value[std::size_t(i)][q] - Evaluate(x, theta[std::size_t(i)][q]);
        residual(Eigen::Index(sample[std::size_t(i)][q]), i) = e;
        all.push_back(std::abs(e));
      }
    }
    return all;
  };
  auto robust_sigma = [](std::vector<double> all) {
    if (all.empty()) return 1.0;
    std::nth_element(all.begin(), all.begin() + std::ptrdiff_t(all.size() / 2), all.end());
    return std::max(1.4826 * all[all.size() / 2], 1e-6);
  };
  // The scale re-estimated from each Huber fit's residuals (the least
  // squares fit's are pulled toward the outliers).
  const bool given = std::isfinite(options.ridge_noise_mm) && options.ridge_noise_mm > 0;
  noise_mm = given ? options.ridge_noise_mm : robust_sigma(residuals(1, 1));
  for (int round = 0; round < (given ? 1 : kScaleRounds); ++round) {
    const std::vector<double> all = residuals(noise_mm, options.robust_iterations);
    if (!given) noise_mm = robust_sigma(all);
  }

  LocationRecording kept = r;
  rejected = 0;
  std::vector<double> inliers;  // |residual| of the frames kept
  for (std::size_t j = 0; j < m; ++j) {
    double chi2 = 0;
    int df = 0;
    for (int i = 0; i < n; ++i) {
      const double e = residual(Eigen::Index(j), i);
      if (std::isfinite(e)) chi2 += (e / noise_mm) * (e / noise_mm), ++df;
    }
    if (df > 0 && chi2 > ChiSquareCut(df)) {
      kept.samples[j].l.setConstant(std::numeric_limits<double>::quiet_NaN());
      ++rejected;
    } else {
      for (int i = 0; i < n; ++i)
        if (std::isfinite(residual(Eigen::Index(j), i))) inliers.push_back(std::abs(residual(Eigen::Index(j), i)));
    }
  }
  // What the document states: the noise of the frames kept (the scale
  // above is the MAD's over all, which outliers inflate by ~1/4 at a sixth).
  if (!given && !inliers.empty()) noise_mm = robust_sigma(inliers);
  return kept;
}

LocationCorrection FitLocation(const MarkerShape& nominal, const PoseSolver& solver, const LocationRecording& given,
                               int index, const ShapeCalibrationOptions& options) {
  int folds = 0;
  const std::vector<int> fold = TurnFolds(given, index, folds);
  LocationCorrection out;
  out.where = given.where;
  out.frames = static_cast<int>(std::count_if(given.samples.begin(), given.samples.end(), [](const RidgeSample& s) {
    return s.l.size() > 0 && s.l.array().isFinite().any();
  }));
  const LocationRecording r = options.robust_order >= 0
                                  ? RejectOutlierFrames(nominal, given, options, out.rejected_frames, out.ridge_noise_mm)
                                  : given;

  // Method 1.
  const SeriesFit shape = FitChannels(RidgeResiduals(nominal, r, index, fold, options.min_ridge_samples), folds,
                                      options, index, r.where);
  out.ridges = shape.curves;
  if (!options.shared_shaft_offset) RemoveShaftOffset(out.ridges);
  out.order = shape.order;
  out.cv_rms = shape.cv_rms;

  // Method 2, on the frames where every ridge was seen.
  Channel theta_error, t_error;
  for (std::size_t j = 0; j < r.samples.size(); ++j) {
    const RidgeSample& s = r.samples[j];
    if (!s.l.allFinite()) continue;
    const PoseSolution p = solver.Solve(s.l);
    for (Channel* c : {&theta_error, &t_error}) {
      c->theta.push_back(p.theta);
      c->fold.push_back(fold[j]);
    }
    theta_error.value.push_back(AngleDifference(p.theta, s.theta));
    t_error.value.push_back(p.t - s.t);
  }
  const SeriesFit theta_fit = FitChannels({theta_error}, folds, options, index, r.where);
  SeriesFit t_fit = FitChannels({t_error}, folds, options, index, r.where);
  if (!options.shared_shaft_offset) t_fit.curves[0].poly[0] = 0;  // the location's unknown shaft offset
  out.theta_error = theta_fit.curves[0];
  out.t_error = t_fit.curves[0];
  out.theta_order = theta_fit.order, out.theta_cv_rms = theta_fit.cv_rms;
  out.t_order = t_fit.order, out.t_cv_rms = t_fit.cv_rms;
  return out;
}

// The weight of each location's correction in the affine trend: the
// inverse variance of its coefficients, frames / ridge_noise^2 (a fit's
// coefficient errors scale as the ridge noise over the square root of the
// frames). In volumes the noise grows with depth (the PSF widens: 0.12 mm
// per ridge at 35 mm, 0.23 mm at 65 mm on the volume bench) and fewer
// frames are tracked there, so a deep location's c_m is a few times
// noisier than a shallow one's. Equal weights when any location lacks the
// statistics (corrections stored without them).
Eigen::VectorXd TrendWeights(const std::vector<LocationCorrection>& corrections) {
  Eigen::VectorXd w(static_cast<Eigen::Index>(corrections.size()));
  for (std::size_t m = 0; m < corrections.size(); ++m) {
    const LocationCorrection& c = corrections[m];
    if (!(c.frames > c.rejected_frames && c.ridge_noise_mm > 0)) return Eigen::VectorXd::Ones(w.size());
    w(Eigen::Index(m)) = (c.frames - c.rejected_frames) / (c.ridge_noise_mm * c.ridge_noise_mm);
  }
  return w / w.mean();
}

}  // namespace

ShapeCalibrationError::ShapeCalibrationError(int location, const MarkerLocation& where, const std::string& problem)
    : std::runtime_error("marker shape calibration: location " + std::to_string(location) + " " + Describe(where) +
                         ": " + problem),
      location_(location) {}

ShapeCalibrationError::ShapeCalibrationError(const std::string& problem)
    : std::runtime_error("marker shape calibration: " + problem) {}

MarkerShape AddShapeCorrection(const MarkerShape& nominal, const std::vector<RidgeCurve>& correction,
                               std::string name) {
  if (static_cast<int>(correction.size()) != nominal.ridges()) {
    throw std::invalid_argument("shape correction has " + std::to_string(correction.size()) + " ridges, " +
                                nominal.name() + " has " + std::to_string(nominal.ridges()));
  }
  std::vector<ShapePiece> pieces = nominal.pieces();
  for (ShapePiece& piece : pieces) {
    for (std::size_t i = 0; i < correction.size(); ++i) AddScaled(piece.ridges[i], correction[i], 1.0);
  }
  return MarkerShape(std::move(name), std::move(pieces));
}

std::string_view ToString(ShapeInterpolation interpolation) {
  return interpolation == ShapeInterpolation::kInverseDistance ? "eq38" : "affine-trend+eq38";
}

std::optional<ShapeInterpolation> ShapeInterpolationFromString(std::string_view name) {
  for (ShapeInterpolation i : {ShapeInterpolation::kInverseDistance, ShapeInterpolation::kAffineTrendPlusInverseDistance}) {
    if (ToString(i) == name) return i;
  }
  return std::nullopt;
}

ShapeCalibration::ShapeCalibration(MarkerShape nominal, std::vector<LocationCorrection> corrections,
                                   double mm_per_radian, ShapeInterpolation interpolation)
    : nominal_(std::move(nominal)),
      corrections_(std::move(corrections)),
      mm_per_radian_(mm_per_radian),
      interpolation_(interpolation) {
  if (!(mm_per_radian_ > 0) || !std::isfinite(mm_per_radian_)) {
    throw ShapeCalibrationError("the mm-per-radian weight of eq. (38) must be positive and finite");
  }
  const int count = static_cast<int>(corrections_.size());
  for (int a = 0; a < count; ++a) {
    for (int b = 0; b < a; ++b) {
      if (Distance(corrections_[a].where, corrections_[b].where) < kSameLocation) {
        throw ShapeCalibrationError(a, corrections_[a].where, "duplicates location " + std::to_string(b));
      }
    }
  }
  // Eq. (38) interpolates over (x, z, phi): the locations must not all lie
  // in one plane of that space.
  Eigen::MatrixXd points(3, count);
  for (int m = 0; m < count; ++m) {
    const MarkerLocation& w = corrections_[m].where;
    points.col(m) << w.x, w.z, mm_per_radian_ * w.phi;
  }
  bool spans = count >= 4;
  if (spans) {
    const Eigen::MatrixXd centred = points.colwise() - points.rowwise().mean();
    const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::MatrixXd>(centred).singularValues();
    spans = sv(2) > 1e-6 * sv(0);
  }
  if (!spans) {
    throw ShapeCalibrationError(std::to_string(count) +
                                " calibration location(s) do not span (x, z, phi): eq. (38) needs at least 4 "
                                "not in one plane (the paper uses 15: pitch 30, 45, 60 deg at five points)");
  }
  // The affine trend's least-squares weights (see CorrectionAt), each c_m
  // weighted by the inverse variance of its estimate (TrendWeights).
  centroid_ = points.rowwise().mean();
  Eigen::MatrixXd design(count, 4);
  for (int m = 0; m < count; ++m) design.row(m) << 1, (points.col(m) - centroid_).transpose();
  const Eigen::VectorXd weight = TrendWeights(corrections_);
  const Eigen::MatrixXd weighted = weight.asDiagonal() * design;
  trend_ = (design.transpose() * weighted).ldlt().solve(weighted.transpose());
  hat_ = design * trend_;
}

ShapeCalibration ShapeCalibration::Fit(const MarkerShape& nominal, const std::vector<LocationRecording>& recordings,
                                       const ShapeCalibrationOptions& options) {
  if (options.min_order < 1 || options.max_order < options.min_order) {
    throw ShapeCalibrationError("the order range must satisfy 1 <= min_order <= max_order");
  }
  const PoseSolver solver(nominal);
  std::vector<LocationCorrection> corrections;
  for (std::size_t m = 0; m < recordings.size(); ++m) {
    corrections.push_back(FitLocation(nominal, solver, recordings[m], static_cast<int>(m), options));
  }
  if (options.shared_shaft_offset) RemoveSharedShaftOffset(corrections);
  return ShapeCalibration(nominal, std::move(corrections), options.mm_per_radian, options.interpolation);
}

double ShapeCalibration::Distance(const MarkerLocation& a, const MarkerLocation& b) const {
  return mm_per_radian_ * std::abs(a.phi - b.phi) + std::hypot(a.x - b.x, a.z - b.z);
}

// Eq. (38) alone is a weighted mean of the c_m: between the locations it
// flattens any trend of the correction over (x, z, phi) towards the nearest
// ones, and the acoustic shift of the ridges changes smoothly across the
// image volume. On the simulated bench that interpolation error was what
// was left after correction (held-out theta error ~0.013 rad for every
// marker drawn, the same with and without noise; with no acoustic shift,
// 1/20 .. 1/80 of the nominal error), so a marker whose manufacturing error
// barely moves theta (most of it common to all ridges) reached only 1/3 of
// the nominal error, not 1/5. So the correction is split into an affine
// trend over (x, z, w phi), fitted by least squares to the c_m, and the
// remainder, which eq. (38) interpolates:
//
//   c(p) = T(p) + sum_m (c_m - T(p_m)) / d_m / sum_m 1 / d_m.
//
// A correction affine over the locations is reproduced exactly, d_m = 0
// still returns c_m, and everything is linear in the c_m, so c(p) is
// sum_k lambda_k c_k with lambda_k = beta_k(p) + omega_k - sum_m omega_m H_mk
// (beta: the trend's weights at p, omega: eq. (38)'s, H the hat matrix).
LocationCorrection ShapeCalibration::CorrectionAt(const MarkerLocation& where) const {
  const std::size_t count = corrections_.size();
  Eigen::VectorXd omega(static_cast<Eigen::Index>(count));
  double total = 0;
  for (std::size_t m = 0; m < count; ++m) {
    const LocationCorrection& c = corrections_[m];
    const double d = Distance(where, c.where);
    if (d == 0) {
      LocationCorrection exact = c;
      exact.where = where;
      return exact;
    }
    omega(static_cast<Eigen::Index>(m)) = 1 / d;
    total += 1 / d;
  }
  omega /= total;
  Eigen::VectorXd lambda = omega;
  if (interpolation_ == ShapeInterpolation::kAffineTrendPlusInverseDistance) {
    const Eigen::Vector4d p(1, where.x - centroid_(0), where.z - centroid_(1),
                            mm_per_radian_ * where.phi - centroid_(2));
    lambda = trend_.transpose() * p + omega - hat_.transpose() * omega;
  }
  std::vector<double> weight(lambda.data(), lambda.data() + lambda.size());
  LocationCorrection out;
  out.where = where;
  out.ridges.resize(static_cast<std::size_t>(nominal_.ridges()));
  for (std::size_t m = 0; m < corrections_.size(); ++m) {
    const LocationCorrection& c = corrections_[m];
    const double w = weight[m];
    for (std::size_t i = 0; i < out.ridges.size(); ++i) AddScaled(out.ridges[i], c.ridges[i], w);
    AddScaled(out.theta_error, c.theta_error, w);
    AddScaled(out.t_error, c.t_error, w);
    out.order = std::max(out.order, c.order);
    out.theta_order = std::max(out.theta_order, c.theta_order);
    out.t_order = std::max(out.t_order, c.t_order);
  }
  return out;
}

MarkerShape ShapeCalibration::CorrectedShape(const MarkerLocation& where) const {
  return AddShapeCorrection(nominal_, CorrectionAt(where).ridges, nominal_.name() + " calibrated at " + Describe(where));
}

PoseSolution ShapeCalibration::CorrectPose(const PoseSolution& nominal_solve, const MarkerLocation& where) const {
  const LocationCorrection c = CorrectionAt(where);
  PoseSolution out = nominal_solve;
  out.theta = WrapAngle(nominal_solve.theta - c.theta_error.Value(nominal_solve.theta));
  out.t = nominal_solve.t - c.t_error.Value(nominal_solve.theta);
  return out;
}

}  // namespace calbench
