#include "rigs/marker/marker_twin.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>

#include "rigs/motion/noise.h"

namespace calbench::rigs {
namespace {

constexpr double kPi = std::numbers::pi;

// Removes the part common to all ridges and constant over theta, then
// scales the peak over the turn and the ridges to `peak`.
void Normalise(std::vector<RidgeCurve>& curves, double peak) {
  double mean = 0;
  for (const RidgeCurve& c : curves) mean += c.poly[0] / static_cast<double>(curves.size());
  double max = 0;
  for (RidgeCurve& c : curves) {
    c.poly[0] -= mean;
    for (int k = 0; k < 720; ++k) max = std::max(max, std::abs(c.Value(2 * kPi * k / 720)));
  }
  for (RidgeCurve& c : curves) {
    for (auto* v : {&c.poly, &c.cos, &c.sin}) {
      for (double& a : *v) a *= peak / max;
    }
  }
}

MarkerTwinConfig Checked(const MarkerTwinConfig& c) {
  if (!(c.manufacturing_peak_mm >= 0) || !(c.acoustic_peak_mm >= 0)) {
    throw std::invalid_argument("marker twin: the manufacturing and acoustic peaks must be >= 0 mm");
  }
  return c;
}

}  // namespace

MarkerTwin::MarkerTwin(MarkerShape design, MarkerTwinConfig config)
    : design_(std::move(design)), config_(Checked(config)), true_shape_(design_) {
  const int n = design_.ridges();
  std::mt19937 rng(static_cast<std::mt19937::result_type>(config_.seed));
  std::normal_distribution<double> normal;
  RidgeCurve common{{0}, {}, {}};
  for (int k = 1; k <= 3; ++k) {
    common.cos.push_back(normal(rng) / k);
    common.sin.push_back(normal(rng) / k);
  }
  manufacturing_.resize(static_cast<std::size_t>(n));
  for (RidgeCurve& c : manufacturing_) {
    c.poly = {normal(rng)};
    for (int k = 1; k <= 3; ++k) {
      c.cos.push_back(normal(rng) / k + common.cos[static_cast<std::size_t>(k - 1)]);
      c.sin.push_back(normal(rng) / k + common.sin[static_cast<std::size_t>(k - 1)]);
    }
  }
  Normalise(manufacturing_, config_.manufacturing_peak_mm);
  shift_.resize(static_cast<std::size_t>(n));
  for (RidgeCurve& c : shift_) c = RidgeCurve{{normal(rng)}, {normal(rng)}, {normal(rng)}};
  Normalise(shift_, config_.acoustic_peak_mm);
  true_shape_ = AddShapeCorrection(design_, manufacturing_, design_.name() + " (manufactured)");
}

double MarkerTwin::AcousticField(const MarkerLocation& w) {
  const double xi = w.x / 25, zeta = (w.z - 50) / 30, eta = (w.phi - 45 * kPi / 180) / (25 * kPi / 180);
  return 0.45 * xi + 0.3 * zeta + 0.25 * eta * std::cos(0.5 * xi);
}

Eigen::VectorXd MarkerTwin::AcousticShift(const MarkerLocation& where, double theta) const {
  const double field = AcousticField(where);
  Eigen::VectorXd s(design_.ridges());
  for (int i = 0; i < s.size(); ++i) s(i) = field * shift_[static_cast<std::size_t>(i)].Value(theta);
  return s;
}

Eigen::VectorXd MarkerTwin::ShapeError(const MarkerLocation& where, double theta) const {
  Eigen::VectorXd e = AcousticShift(where, theta);
  for (int i = 0; i < e.size(); ++i) e(i) += manufacturing_[static_cast<std::size_t>(i)].Value(theta);
  return e;
}

Eigen::VectorXd MarkerTwin::TrueRidges(const MarkerLocation& where, double theta, double t) const {
  return true_shape_.Value(theta) + AcousticShift(where, theta) +
         Eigen::VectorXd::Constant(design_.ridges(), t);
}

// ----------------------------------------------------------------------------

SimRidgeSource::SimRidgeSource(std::string name, std::shared_ptr<const MarkerTwin> twin,
                               SimRidgeSourceConfig config)
    : RidgeSource(std::move(name)), twin_(std::move(twin)), config_(config) {
  if (!(config_.ridge_noise_mm >= 0) || !(config_.axis_noise_rad >= 0) || !(config_.sleeve_radius_mm >= 0) ||
      !(config_.dropout >= 0 && config_.dropout < 1)) {
    throw DeviceError(this->name(), "noise, axis noise and sleeve radius must be >= 0 and dropout in [0, 1)");
  }
}

void SimRidgeSource::on_configure() {
  if (config_.absent) fail("not found (no ultrasound volume source answers)");
}

RidgeObservation SimRidgeSource::Observe(const MarkerLocation& where, double true_theta, double true_t,
                                         uint64_t key) {
  require_active("observe the marker's ridges");
  if (config_.stop_answering_after > 0 && answered_ >= config_.stop_answering_after) {
    fail("stopped answering after " + std::to_string(answered_) + " frames");
  }
  ++answered_;
  const int n = twin_->design().ridges();
  // Streams: 0 .. n-1 ridge noise, n and n+1 the axis error, n+2+i dropout.
  const auto gaussian = [&](int stream) { return HashGaussian(config_.seed, KeyedStream(stream, key), 0); };
  const double d_r = config_.axis_noise_rad * gaussian(n), d_s = config_.axis_noise_rad * gaussian(n + 1);
  const double scale = std::cos(std::hypot(d_r, d_s));
  RidgeObservation o{twin_->TrueRidges(where, true_theta, true_t)};
  for (int i = 0; i < n; ++i) {
    o.l(i) = o.l(i) * scale + config_.sleeve_radius_mm * d_r + config_.ridge_noise_mm * gaussian(i);
    if (config_.dropout > 0 && HashUniform(config_.seed, KeyedStream(n + 2 + i, key), 0) < config_.dropout) {
      o.l(i) = std::numeric_limits<double>::quiet_NaN();
    }
  }
  return o;
}

}  // namespace calbench::rigs
