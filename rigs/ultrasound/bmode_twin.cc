#include "rigs/ultrasound/bmode_twin.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "rigs/motion/noise.h"

namespace calbench::rigs {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kPulsePhases = 32;        // sub-sample offsets of the tabulated pulse
constexpr double kPulseSupport = 4;     // pulse and filters cut at 4 sigma
constexpr double kBeamSupport = 3;      // scatterers beyond 3 beam sigmas are skipped
constexpr double kCellMm = 1;           // scatterer cells (hash keys)
// Hash streams of the medium seed.
constexpr std::uint64_t kScattererStream = 0x5ca77e12;
constexpr std::uint64_t kNoiseStream = 0x0e1ec7f0;
constexpr std::uint64_t kNeedleStream = 0x0eed1e5;

// -6 dB (half amplitude) full width of a Gaussian = 2 sqrt(2 ln 2) sigma.
const double kFwhmPerSigma = 2 * std::sqrt(2 * std::log(2.0));

void Require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("B-mode twin: " + what);
}

// mm per microsecond of round trip: depth = c t / 2 with c in m/s = mm/ms.
double DepthPerMicrosecond(double speed_m_per_s) { return speed_m_per_s * 1e-3 / 2; }

// A Gaussian beam of aperture half-width a focused at f (1/e amplitude
// radius at depth y), wavelength lambda.
double GaussianBeamRadius(double lambda, double a, double f, double y) {
  const double w0 = lambda * f / (kPi * a);
  const double rayleigh = kPi * w0 * w0 / lambda;
  const double dz = (y - f) / rayleigh;
  return w0 * std::sqrt(1 + dz * dz);
}

// Standard normal CDF: the fraction of a Gaussian beam inside an edge.
double NormalCdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// Adds Gaussian noise of std sigma to every value, keyed to (seed, frame).
void AddNoise(std::uint64_t seed, std::uint64_t frame, float sigma, std::vector<float>& values) {
  SplitMix random(seed ^ KeyedStream(kNoiseStream, frame));
  for (std::size_t i = 0; i < values.size(); i += 2) {
    const auto [x, y] = random.GaussianPair();
    values[i] += float(sigma * x);
    if (i + 1 < values.size()) values[i + 1] += float(sigma * y);
  }
}

}  // namespace

double WaterSpeedOfSound(double t) {
  if (!(t >= 0 && t <= 95)) {
    throw std::invalid_argument("water speed of sound: temperature " + std::to_string(t) +
                                " deg C outside the formula's 0 .. 95 deg C");
  }
  // Marczak (1997), c in m/s, t in deg C.
  return 1.402385e3 + t * (5.038813 + t * (-5.799136e-2 + t * (3.287156e-4 + t * (-1.398845e-6 + t * 2.787860e-9))));
}

// The lines being built for one frame.
struct BModeTwin::LineScene {
  std::vector<float> rf;             // before TGC, line-major
  std::vector<double> shadow_depth;  // true depth of the first face each line meets
};

BModeTwin::BModeTwin(const LinearProbe& probe, const ScannerSettings& scanner, const Medium& medium)
    : probe_(probe), scanner_(scanner), medium_(medium) {
  Require(probe.center_frequency_mhz >= 0.5 && probe.center_frequency_mhz <= 50, "centre frequency outside 0.5 .. 50 MHz");
  Require(probe.fractional_bandwidth >= 0.1 && probe.fractional_bandwidth <= 1.5, "fractional bandwidth outside 0.1 .. 1.5");
  Require(probe.sampling_frequency_mhz >= 2.5 * probe.center_frequency_mhz && probe.sampling_frequency_mhz <= 500,
          "sampling frequency below 2.5 x the centre frequency (the RF would alias) or above 500 MHz");
  Require(probe.aperture_mm > 1 && probe.aperture_mm <= 200, "aperture outside 1 .. 200 mm");
  Require(probe.scan_lines >= 2 && probe.scan_lines <= 1024, "scan lines outside 2 .. 1024");
  Require(probe.depth_mm >= 1 && probe.depth_mm <= 300, "depth outside 1 .. 300 mm");
  Require(probe.focus_depth_mm > 0 && probe.elevation_focus_mm > 0, "focus depths must be > 0");
  Require(probe.f_number >= 0.5 && probe.f_number <= 20, "F-number outside 0.5 .. 20");
  Require(probe.elevation_aperture_mm > 0.1 && probe.elevation_aperture_mm <= 50, "elevation aperture outside 0.1 .. 50 mm");
  Require(scanner.assumed_speed_of_sound >= 1000 && scanner.assumed_speed_of_sound <= 2000 &&
              medium.speed_of_sound >= 1000 && medium.speed_of_sound <= 2000,
          "speed of sound outside 1000 .. 2000 m/s");
  Require(scanner.width >= 8 && scanner.height >= 8 && scanner.width <= 8192 && scanner.height <= 8192,
          "image size outside 8 .. 8192 px");
  Require(scanner.pixel_spacing_u_mm >= 0 && scanner.pixel_spacing_v_mm >= 0, "pixel spacing must be >= 0 (0 = auto)");
  Require(scanner.dynamic_range_db > 0, "dynamic range must be > 0 dB");
  Require(medium.scatterer_density_per_mm3 >= 0 && medium.scatterer_density_per_mm3 <= 2000,
          "scatterer density outside 0 .. 2000 per mm^3");
  Require(medium.attenuation_db_per_cm_mhz >= 0 && medium.rf_noise >= 0 && medium.scatterer_amplitude >= 0 &&
              medium.face_reflection >= 0 && medium.specular_lobe_deg > 0 && medium.solid_transmission >= 0,
          "medium amplitudes, attenuation and noise must be >= 0 (the lobe > 0)");

  const double fs = probe.sampling_frequency_mhz;
  const double mm_per_sample_assumed = DepthPerMicrosecond(scanner.assumed_speed_of_sound) / fs;
  const double mm_per_sample_true = DepthPerMicrosecond(medium.speed_of_sound) / fs;
  num_samples_ = int(std::ceil(probe.depth_mm / mm_per_sample_assumed)) + 1;
  line_pitch_mm_ = probe.aperture_mm / probe.scan_lines;

  // The pulse: its amplitude spectrum is a Gaussian of -6 dB width
  // B = fractional_bandwidth f0, i.e. sigma_f = B / kFwhmPerSigma, and the
  // envelope's sigma in time is 1 / (2 pi sigma_f).
  const double sigma_f = probe.fractional_bandwidth * probe.center_frequency_mhz / kFwhmPerSigma;
  sigma_t_samples_ = fs / (2 * kPi * sigma_f);
  // Demodulation low-pass: twice the pulse's spectral sigma passes the echo
  // (its own envelope widens by sqrt(1 + 1/4), 12 %) and removes the 2 f0
  // product (by exp(-(2 f0)^2 / 2 (2 sigma_f)^2): -70 dB at the L14-5's 60 %).
  lowpass_sigma_samples_ = fs / (2 * kPi * 2 * sigma_f);

  pulse_half_taps_ = int(std::ceil(kPulseSupport * sigma_t_samples_));
  const int taps = 2 * pulse_half_taps_ + 1;
  pulse_table_.resize(std::size_t(kPulsePhases * taps));
  const double omega = 2 * kPi * probe.center_frequency_mhz / fs;  // rad per sample
  for (int phase = 0; phase < kPulsePhases; ++phase) {
    const double frac = double(phase) / kPulsePhases;
    for (int j = 0; j < taps; ++j) {
      const double t = j - pulse_half_taps_ - frac;
      pulse_table_[std::size_t(phase * taps + j)] =
          float(std::exp(-t * t / (2 * sigma_t_samples_ * sigma_t_samples_)) * std::cos(omega * t));
    }
  }

  // Beams, attenuation and TGC per sample.
  const double lambda = medium.speed_of_sound * 1e-3 / probe.center_frequency_mhz;  // mm
  const double a_tx = std::min(probe.focus_depth_mm / (2 * probe.f_number), probe.aperture_mm / 2);
  const double a_elev = probe.elevation_aperture_mm / 2;
  const double atten_db_per_mm = medium.attenuation_db_per_cm_mhz * probe.center_frequency_mhz / 10;
  tgc_db_per_cm_ = scanner.tgc_db_per_cm >= 0 ? scanner.tgc_db_per_cm : 2 * atten_db_per_mm * 10;
  beam_.resize(std::size_t(num_samples_));
  attenuation_.resize(std::size_t(num_samples_));
  tgc_.resize(std::size_t(num_samples_));
  for (int s = 0; s < num_samples_; ++s) {
    const double y = std::max(s * mm_per_sample_true, 1e-3);
    const double w_tx = GaussianBeamRadius(lambda, a_tx, probe.focus_depth_mm, y);
    // Dynamic receive focus: the aperture grows with depth at constant
    // F-number, so the receive beam is focused everywhere.
    const double a_rx = std::min(y / (2 * probe.f_number), probe.aperture_mm / 2);
    const double w_rx = lambda * y / (kPi * a_rx);
    const double w_elev = GaussianBeamRadius(lambda, a_elev, probe.elevation_focus_mm, y);
    // Two-way amplitude exp(-x^2 / w_tx^2) exp(-x^2 / w_rx^2).
    beam_[std::size_t(s)].lateral_mm = 1 / std::sqrt(2 * (1 / (w_tx * w_tx) + 1 / (w_rx * w_rx)));
    beam_[std::size_t(s)].elevation_mm = w_elev / 2;
    attenuation_[std::size_t(s)] = float(std::pow(10.0, -2 * atten_db_per_mm * y / 20));
    const double displayed_cm = s * mm_per_sample_assumed / 10;
    tgc_[std::size_t(s)] = float(std::pow(10.0, tgc_db_per_cm_ * displayed_cm / 20));
  }

  // Image geometry and truth.
  const double first_line_x = LineX(0);
  const double span = LineX(probe.scan_lines - 1) - first_line_x;
  const double s_u = scanner.pixel_spacing_u_mm > 0 ? scanner.pixel_spacing_u_mm : span / (scanner.width - 1);
  const double s_v = scanner.pixel_spacing_v_mm > 0 ? scanner.pixel_spacing_v_mm : probe.depth_mm / scanner.height;
  image_x0_mm_ = scanner.pixel_spacing_u_mm > 0 ? -s_u * (scanner.width - 1) / 2 : first_line_x;
  truth_.depth_scale = medium.speed_of_sound / scanner.assumed_speed_of_sound;
  truth_.nominal_pixel_spacing_mm = {s_u, s_v};
  truth_.pixel_spacing_mm = {s_u, s_v * truth_.depth_scale};
  truth_.T_transducer_image =
      probe.T_transducer_array * RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(image_x0_mm_, 0, 0));

  column_line_.resize(std::size_t(scanner.width));
  column_weight_.resize(std::size_t(scanner.width));
  for (int u = 0; u < scanner.width; ++u) {
    const double line = (image_x0_mm_ + u * s_u - first_line_x) / line_pitch_mm_;
    const bool inside = line >= -1e-9 && line <= probe.scan_lines - 1 + 1e-9;
    const int l0 = std::clamp(int(std::floor(line)), 0, probe.scan_lines - 2);
    column_line_[std::size_t(u)] = inside ? l0 : -1;
    column_weight_[std::size_t(u)] = float(std::clamp(line - l0, 0.0, 1.0));
  }
  row_sample_.resize(std::size_t(scanner.height));
  row_weight_.resize(std::size_t(scanner.height));
  for (int v = 0; v < scanner.height; ++v) {
    const double sample = v * s_v / mm_per_sample_assumed;
    const int s0 = std::clamp(int(std::floor(sample)), 0, num_samples_ - 2);
    row_sample_[std::size_t(v)] = sample <= num_samples_ - 1 ? s0 : -1;
    row_weight_[std::size_t(v)] = float(std::clamp(sample - s0, 0.0, 1.0));
  }
}

double BModeTwin::LineX(double line) const { return (line + 0.5) * line_pitch_mm_ - probe_.aperture_mm / 2; }

double BModeTwin::ColumnOfLine(double line) const {
  return (LineX(line) - image_x0_mm_) / truth_.nominal_pixel_spacing_mm.x();
}

double BModeTwin::RowOfSample(double sample) const {
  const double mm_per_sample_assumed = DepthPerMicrosecond(scanner_.assumed_speed_of_sound) / probe_.sampling_frequency_mhz;
  return sample * mm_per_sample_assumed / truth_.nominal_pixel_spacing_mm.y();
}

BeamSigmas BModeTwin::BeamAt(double depth_mm) const {
  const double mm_per_sample_true = DepthPerMicrosecond(medium_.speed_of_sound) / probe_.sampling_frequency_mhz;
  const int s = std::clamp(int(std::lround(depth_mm / mm_per_sample_true)), 0, num_samples_ - 1);
  return beam_[std::size_t(s)];
}

double BModeTwin::PulseSigmaMm() const {
  return sigma_t_samples_ * DepthPerMicrosecond(medium_.speed_of_sound) / probe_.sampling_frequency_mhz;
}

void BModeTwin::AddFaceEchoes(const Phantom& phantom, const RigidTransform& T_array_phantom, LineScene& scene) const {
  const double fs = probe_.sampling_frequency_mhz;
  const double samples_per_mm = fs / DepthPerMicrosecond(medium_.speed_of_sound);
  const double omega = 2 * kPi * probe_.center_frequency_mhz / fs;
  const double lobe = medium_.specular_lobe_deg * kPi / 180;
  const RigidTransform T_phantom_array = T_array_phantom.inverse();
  const std::vector<Plane> planes = FacePlanesIn(phantom, T_array_phantom);
  struct Echo {
    double depth, amplitude, sigma_samples;
  };
  std::vector<Echo> echoes;
  for (int l = 0; l < probe_.scan_lines; ++l) {
    const double x = LineX(l);
    echoes.clear();
    double shadow = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < planes.size(); ++k) {
      const Eigen::Vector3d& m = planes[k].normal;
      // The face must face the probe (its normal against the beam).
      if (!(m.y() < -1e-6)) continue;
      const double y = (planes[k].offset - m.x() * x) / m.y();
      if (!(y > 0) || y * samples_per_mm > num_samples_ + 4 * pulse_half_taps_) continue;
      const BeamSigmas beam = BeamAt(y);
      const double inside =
          SignedDistanceInFace(phantom.faces[k], T_phantom_array * Eigen::Vector3d(x, y, 0));
      if (inside > 0) shadow = std::min(shadow, y);
      const double edge = NormalCdf(inside / beam.lateral_mm);
      if (edge < 1e-4) continue;
      const double theta = std::acos(std::min(1.0, -m.y()));
      // Depth spread across the beam: the face's depth slopes by m_x / m_y
      // laterally and m_z / m_y in elevation.
      const double slope_l = m.x() / m.y(), slope_e = m.z() / m.y();
      const double spread_mm = std::hypot(slope_l * beam.lateral_mm, slope_e * beam.elevation_mm);
      const double sigma = std::hypot(sigma_t_samples_, spread_mm * samples_per_mm);
      // Spread incoherently, the echo keeps its energy: amplitude ~ sqrt(sigma_t / sigma).
      const double amplitude = medium_.face_reflection * std::exp(-theta * theta / (2 * lobe * lobe)) * edge *
                               std::sqrt(sigma_t_samples_ / sigma);
      echoes.push_back({y, amplitude, sigma});
    }
    scene.shadow_depth[std::size_t(l)] = shadow;
    float* rf = scene.rf.data() + std::size_t(l) * std::size_t(num_samples_);
    for (const Echo& e : echoes) {
      // A face behind the first one is seen through the solid.
      const double through = e.depth > shadow + 1e-6 ? medium_.solid_transmission : 1.0;
      const double centre = e.depth * samples_per_mm;
      const int half = int(std::ceil(kPulseSupport * e.sigma_samples));
      const int lo = std::max(0, int(std::floor(centre)) - half);
      const int hi = std::min(num_samples_ - 1, int(std::ceil(centre)) + half);
      const int s_att = std::clamp(int(std::lround(centre)), 0, num_samples_ - 1);
      const double a = e.amplitude * through * attenuation_[std::size_t(s_att)];
      for (int s = lo; s <= hi; ++s) {
        const double t = s - centre;
        rf[s] += float(a * std::exp(-t * t / (2 * e.sigma_samples * e.sigma_samples)) * std::cos(omega * t));
      }
    }
  }
}

void BModeTwin::AddScatterers(const RigidTransform& T_array_phantom, LineScene& scene) const {
  const double density = medium_.scatterer_density_per_mm3;
  if (density <= 0 || medium_.scatterer_amplitude <= 0) return;
  const double max_depth = MaxDepthMm();
  double max_elevation = 0, max_lateral = 0;
  for (const BeamSigmas& b : beam_) {
    max_elevation = std::max(max_elevation, b.elevation_mm);
    max_lateral = std::max(max_lateral, b.lateral_mm);
  }
  const double slab = kBeamSupport * max_elevation;
  const double x_lo = LineX(0) - kBeamSupport * max_lateral, x_hi = LineX(probe_.scan_lines - 1) + kBeamSupport * max_lateral;
  // The cells (phantom frame) around the imaged slab of the array frame.
  const RigidTransform T_phantom_array = T_array_phantom.inverse();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d corner((c & 1) ? x_hi : x_lo, (c & 2) ? max_depth : 0.0, (c & 4) ? slab : -slab);
    const Eigen::Vector3d p = T_phantom_array * corner;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3i c_lo = (lo / kCellMm).array().floor().cast<int>();
  const Eigen::Vector3i c_hi = (hi / kCellMm).array().floor().cast<int>();
  const double per_cell = density * kCellMm * kCellMm * kCellMm;
  const int whole = int(std::floor(per_cell));
  const double extra = per_cell - whole;
  const double cell_reach = kCellMm * std::sqrt(3.0);
  const Eigen::Matrix3d& R = T_array_phantom.rotation();
  const Eigen::Vector3d& t = T_array_phantom.translation();
  for (int ix = c_lo.x(); ix <= c_hi.x(); ++ix) {
    for (int iy = c_lo.y(); iy <= c_hi.y(); ++iy) {
      for (int iz = c_lo.z(); iz <= c_hi.z(); ++iz) {
        const Eigen::Vector3d origin = Eigen::Vector3d(ix, iy, iz) * kCellMm;
        const Eigen::Vector3d centre_a = R * (origin + Eigen::Vector3d::Constant(kCellMm / 2)) + t;
        if (std::abs(centre_a.z()) > slab + cell_reach) continue;
        // One stream per cell, chained so that no two cells share one.
        const std::uint64_t stream = KeyedStream(
            KeyedStream(KeyedStream(kScattererStream, std::uint64_t(std::int64_t(ix))), std::uint64_t(std::int64_t(iy))),
            std::uint64_t(std::int64_t(iz)));
        SplitMix random(medium_.seed ^ stream);
        const int count = whole + (random.Uniform() < extra ? 1 : 0);
        for (int k = 0; k < count; ++k) {
          const Eigen::Vector3d p_phantom =
              origin + kCellMm * Eigen::Vector3d(random.Uniform(), random.Uniform(), random.Uniform());
          const double gaussian = random.GaussianPair().first;  // drawn always: the sequence stays aligned
          AddPointReflector(R * p_phantom + t, medium_.scatterer_amplitude * gaussian, scene);
        }
      }
    }
  }
}

double BModeTwin::MaxDepthMm() const {
  return (num_samples_ - 1) * DepthPerMicrosecond(medium_.speed_of_sound) / probe_.sampling_frequency_mhz;
}

void BModeTwin::AddNeedleEcho(const NeedleTarget& needle, const RigidTransform& T_array_phantom,
                              LineScene& scene) const {
  const Eigen::Vector3d axis = needle.direction.normalized();  // phantom frame
  // The cross-section's basis, fixed to the needle (phantom frame).
  const Eigen::Vector3d e1 = axis.unitOrthogonal(), e2 = axis.cross(e1);
  const Eigen::Vector3d p0 = T_array_phantom * needle.point, d = T_array_phantom.rotation() * axis;
  double max_elevation = 0, max_lateral = 0;
  for (const BeamSigmas& b : beam_) {
    max_elevation = std::max(max_elevation, b.elevation_mm);
    max_lateral = std::max(max_lateral, b.lateral_mm);
  }
  // The part of the needle (s along its axis from `point`) that can reach
  // the imaged slab: bounded by the slab, the depth and the lines' reach,
  // so the work is bounded whatever the pose.
  double lo = -std::numeric_limits<double>::infinity(), hi = -lo;
  const auto clip = [&](double p, double dp, double a, double b) {
    if (std::abs(dp) < 1e-12) {
      if (p < a || p > b) hi = lo;
      return;
    }
    const double s1 = (a - p) / dp, s2 = (b - p) / dp;
    lo = std::max(lo, std::min(s1, s2));
    hi = std::min(hi, std::max(s1, s2));
  };
  const double r = needle.radius_mm, reach = kBeamSupport * max_lateral + r;
  clip(p0.z(), d.z(), -kBeamSupport * max_elevation - r, kBeamSupport * max_elevation + r);
  clip(p0.y(), d.y(), -r, MaxDepthMm() + r);
  clip(p0.x(), d.x(), LineX(0) - reach, LineX(probe_.scan_lines - 1) + reach);
  if (!(lo < hi)) return;
  const double rate = needle.reflectors_per_mm;
  // reflection is the RMS amplitude of one millimetre of needle's echo.
  const double amplitude = needle.reflection / std::sqrt(rate);
  const RigidTransform& T = T_array_phantom;
  for (auto k = std::int64_t(std::floor(lo * rate)); k <= std::int64_t(std::ceil(hi * rate)); ++k) {
    SplitMix random(needle.seed ^ KeyedStream(kNeedleStream, std::uint64_t(k)));
    const double s = (double(k) + random.Uniform()) / rate;
    const double rho = r * std::sqrt(random.Uniform()), phi = 2 * kPi * random.Uniform();
    const Eigen::Vector3d p = needle.point + s * axis + rho * (std::cos(phi) * e1 + std::sin(phi) * e2);
    AddPointReflector(T * p, amplitude * random.GaussianPair().first, scene);
  }
}

NeedleCrossingTruth BModeTwin::NeedleCrossing(const NeedleTarget& needle,
                                              const RigidTransform& T_phantom_transducer) const {
  const RigidTransform T_image_phantom = (T_phantom_transducer * truth_.T_transducer_image).inverse();
  const Eigen::Vector3d p = T_image_phantom * needle.point;
  const Eigen::Vector3d d = T_image_phantom.rotation() * needle.direction.normalized();
  NeedleCrossingTruth t;
  t.tilt_rad = std::asin(std::min(1.0, std::abs(d.z())));
  if (std::abs(d.z()) < 1e-9) return t;
  t.crosses = true;
  const Eigen::Vector3d c = p - d * (p.z() / d.z());
  t.image_mm = c.head<2>();
  t.pixel = t.image_mm.cwiseQuotient(truth_.pixel_spacing_mm);
  const double u_first = std::max(0.0, ColumnOfLine(0));
  const double u_last = std::min(scanner_.width - 1.0, ColumnOfLine(probe_.scan_lines - 1));
  t.in_image = t.pixel.x() >= u_first && t.pixel.x() <= u_last && t.pixel.y() >= 0 &&
               t.pixel.y() <= scanner_.height - 1.0 && c.y() <= MaxDepthMm();
  return t;
}

void BModeTwin::AddPointReflector(const Eigen::Vector3d& p, double base_amplitude, LineScene& scene) const {
  const double samples_per_mm = probe_.sampling_frequency_mhz / DepthPerMicrosecond(medium_.speed_of_sound);
  const int taps = 2 * pulse_half_taps_ + 1;
  const double centre = p.y() * samples_per_mm;
  if (!(p.y() > 0) || centre >= num_samples_ - 1) return;
  const int s_near = int(std::lround(centre));
  const BeamSigmas& beam = beam_[std::size_t(s_near)];
  if (std::abs(p.z()) > kBeamSupport * beam.elevation_mm) return;
  const double amplitude = base_amplitude * std::exp(-p.z() * p.z() / (2 * beam.elevation_mm * beam.elevation_mm)) *
                           attenuation_[std::size_t(s_near)];
  const double reach = kBeamSupport * beam.lateral_mm;
  const int l_lo = std::max(0, int(std::ceil((p.x() - reach - LineX(0)) / line_pitch_mm_)));
  const int l_hi = std::min(probe_.scan_lines - 1, int(std::floor((p.x() + reach - LineX(0)) / line_pitch_mm_)));
  const int s0 = int(std::floor(centre));
  int phase = int(std::lround((centre - s0) * kPulsePhases));
  int first = s0 - pulse_half_taps_;
  if (phase == kPulsePhases) {
    phase = 0;
    ++first;
  }
  const float* pulse = pulse_table_.data() + std::size_t(phase * taps);
  const int j_lo = std::max(0, -first), j_hi = std::min(taps - 1, num_samples_ - 1 - first);
  for (int l = l_lo; l <= l_hi; ++l) {
    const double dx = p.x() - LineX(l);
    double a = amplitude * std::exp(-dx * dx / (2 * beam.lateral_mm * beam.lateral_mm));
    if (p.y() > scene.shadow_depth[std::size_t(l)]) a *= medium_.solid_transmission;
    const float af = float(a);
    float* rf = scene.rf.data() + std::size_t(l) * std::size_t(num_samples_);
    for (int j = j_lo; j <= j_hi; ++j) rf[first + j] += af * pulse[j];
  }
}

void BModeTwin::Demodulate(RfLines& lines) const {
  const int n = lines.num_samples;
  const double omega = 2 * kPi * probe_.center_frequency_mhz / probe_.sampling_frequency_mhz;
  const std::size_t count = std::size_t(n);
  std::vector<float> cos_t(count), sin_t(count);
  for (int s = 0; s < n; ++s) {
    cos_t[std::size_t(s)] = float(std::cos(omega * s));
    sin_t[std::size_t(s)] = float(std::sin(omega * s));
  }
  const int half = int(std::ceil(kPulseSupport * lowpass_sigma_samples_));
  std::vector<float> kernel(std::size_t(2 * half + 1));
  double sum = 0;
  for (int j = -half; j <= half; ++j) {
    const double w = std::exp(-j * j / (2 * lowpass_sigma_samples_ * lowpass_sigma_samples_));
    kernel[std::size_t(j + half)] = float(w);
    sum += w;
  }
  for (float& k : kernel) k = float(2 * k / sum);  // unit DC gain, x2: mixing halves the amplitude
  std::vector<float> in_phase(count), quadrature(count);
  lines.envelope.assign(lines.rf.size(), 0.0f);
  for (int l = 0; l < lines.num_lines; ++l) {
    const float* rf = lines.rf.data() + std::size_t(l) * std::size_t(n);
    for (int s = 0; s < n; ++s) {
      in_phase[std::size_t(s)] = rf[s] * cos_t[std::size_t(s)];
      quadrature[std::size_t(s)] = -rf[s] * sin_t[std::size_t(s)];
    }
    float* env = lines.envelope.data() + std::size_t(l) * std::size_t(n);
    for (int s = 0; s < n; ++s) {
      float i_sum = 0, q_sum = 0;
      const int j_lo = std::max(-half, -s), j_hi = std::min(half, n - 1 - s);
      for (int j = j_lo; j <= j_hi; ++j) {
        const float k = kernel[std::size_t(j + half)];
        i_sum += k * in_phase[std::size_t(s + j)];
        q_sum += k * quadrature[std::size_t(s + j)];
      }
      env[s] = std::sqrt(i_sum * i_sum + q_sum * q_sum);
    }
  }
}

ImageU8 BModeTwin::ScanConvert(const RfLines& lines) const {
  // Axially, each line's envelope is interpolated at every image row and
  // log-compressed there (rows are ~4x coarser than RF samples, so this is a
  // quarter of the logs of compressing every sample); laterally the grey
  // levels are interpolated between lines.
  const float gain = float(scanner_.gain_db), range = float(scanner_.dynamic_range_db);
  const int rows = scanner_.height;
  std::vector<float> grey(std::size_t(lines.num_lines) * std::size_t(rows), 0.0f);
  for (int l = 0; l < lines.num_lines; ++l) {
    const float* env = lines.envelope.data() + std::size_t(l) * std::size_t(lines.num_samples);
    float* out = grey.data() + std::size_t(l) * std::size_t(rows);
    for (int v = 0; v < rows; ++v) {
      const int s = row_sample_[std::size_t(v)];
      if (s < 0) continue;
      const float ws = row_weight_[std::size_t(v)];
      const float e = (1 - ws) * env[s] + ws * env[s + 1];
      const float db = 20 * std::log10(std::max(e, 1e-12f)) + gain;
      out[v] = std::clamp(255 * (db + range) / range, 0.0f, 255.0f);
    }
  }
  ImageU8 image(scanner_.width, rows, 0);
  for (int u = 0; u < scanner_.width; ++u) {
    const int l = column_line_[std::size_t(u)];
    if (l < 0) continue;
    const float wl = column_weight_[std::size_t(u)];
    const float* a = grey.data() + std::size_t(l) * std::size_t(rows);
    const float* b = a + rows;
    for (int v = 0; v < rows; ++v) image.at(u, v) = std::uint8_t((1 - wl) * a[v] + wl * b[v] + 0.5f);
  }
  return image;
}

BModeFrame BModeTwin::Render(const Phantom& phantom, const RigidTransform& T_phantom_transducer,
                             std::uint64_t frame_index, const std::vector<NeedleTarget>& needles) const {
  for (const NeedleTarget& n : needles) {
    Require(n.point.allFinite() && n.direction.allFinite() && n.direction.norm() > 1e-9 &&
                n.point.cwiseAbs().maxCoeff() <= 1e6,
            "a needle's axis must be finite, within 1e6 mm, with a non-zero direction");
    Require(n.radius_mm > 0 && n.radius_mm <= 10, "a needle's radius must be in (0, 10] mm");
    Require(n.reflectors_per_mm > 0 && n.reflectors_per_mm <= 1000 && n.reflection >= 0,
            "a needle's reflectors must be in (0, 1000] per mm, its reflection >= 0");
  }
  // Millimetres: a pose beyond a kilometre is a unit slip, and would
  // overflow the scatterer cell indices.
  if (!T_phantom_transducer.matrix().allFinite() || T_phantom_transducer.translation().cwiseAbs().maxCoeff() > 1e6) {
    throw std::invalid_argument("B-mode twin: T_phantom_transducer is not finite or beyond 1e6 mm");
  }
  const RigidTransform T_array_phantom = (T_phantom_transducer * probe_.T_transducer_array).inverse();
  LineScene scene;
  const std::size_t total = std::size_t(probe_.scan_lines) * std::size_t(num_samples_);
  scene.rf.assign(total, 0.0f);
  scene.shadow_depth.assign(std::size_t(probe_.scan_lines), std::numeric_limits<double>::infinity());
  AddFaceEchoes(phantom, T_array_phantom, scene);
  AddScatterers(T_array_phantom, scene);
  for (const NeedleTarget& n : needles) AddNeedleEcho(n, T_array_phantom, scene);

  BModeFrame frame;
  RfLines& lines = frame.lines;
  lines.num_lines = probe_.scan_lines;
  lines.num_samples = num_samples_;
  lines.sampling_frequency_mhz = probe_.sampling_frequency_mhz;
  lines.center_frequency_mhz = probe_.center_frequency_mhz;
  lines.rf = std::move(scene.rf);
  if (medium_.rf_noise > 0) AddNoise(medium_.seed, frame_index, float(medium_.rf_noise), lines.rf);
  for (int l = 0; l < lines.num_lines; ++l) {
    float* rf = lines.rf.data() + std::size_t(l) * std::size_t(num_samples_);
    for (int s = 0; s < num_samples_; ++s) rf[s] *= tgc_[std::size_t(s)];
  }
  Demodulate(lines);
  frame.image = ScanConvert(lines);
  frame.faces = FaceLines(phantom, T_phantom_transducer);
  for (const NeedleTarget& n : needles) frame.needles.push_back(NeedleCrossing(n, T_phantom_transducer));
  return frame;
}

std::vector<FaceLineTruth> BModeTwin::FaceLines(const Phantom& phantom,
                                                const RigidTransform& T_phantom_transducer) const {
  const RigidTransform T_image_phantom = (T_phantom_transducer * truth_.T_transducer_image).inverse();
  const Eigen::Vector2d& s = truth_.pixel_spacing_mm;
  const double u_first = std::max(0.0, ColumnOfLine(0)), u_last = std::min(scanner_.width - 1.0, ColumnOfLine(probe_.scan_lines - 1));
  std::vector<FaceLineTruth> out;
  for (const PhantomFace& face : phantom.faces) {
    FaceLineTruth line;
    line.name = face.name;
    const Plane plane = TransformPlane(T_image_phantom, face.plane);
    const Eigen::Vector3d& m = plane.normal;
    // m . (u s_u, v s_v, 0) = d  =>  v = (d - u s_u m_x) / (s_v m_y).
    if (std::abs(m.y()) > 1e-9) {
      line.v_at_u0 = plane.offset / (s.y() * m.y());
      line.slope = -s.x() * m.x() / (s.y() * m.y());
      // Where the polygon crosses the image plane (z = 0): its u range.
      double u_lo = std::numeric_limits<double>::infinity(), u_hi = -u_lo;
      const std::size_t n = face.polygon.size();
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d a = T_image_phantom * face.polygon[i];
        const Eigen::Vector3d b = T_image_phantom * face.polygon[(i + 1) % n];
        if ((a.z() > 0) == (b.z() > 0)) continue;
        const double u = (a.x() + (b.x() - a.x()) * a.z() / (a.z() - b.z())) / s.x();
        u_lo = std::min(u_lo, u);
        u_hi = std::max(u_hi, u);
      }
      u_lo = std::max(u_lo, u_first);
      u_hi = std::min(u_hi, u_last);
      // Keep the rows inside the image too (v is linear in u).
      const double height = scanner_.height - 1.0;
      if (std::abs(line.slope) > 1e-12) {
        const double u_a = -line.v_at_u0 / line.slope, u_b = (height - line.v_at_u0) / line.slope;
        u_lo = std::max(u_lo, std::min(u_a, u_b));
        u_hi = std::min(u_hi, std::max(u_a, u_b));
      }
      const double v_mid = line.v_at_u0 + line.slope * (u_lo + u_hi) / 2;
      // A face seen from behind (its normal along the beam) gives no echo.
      line.visible = m.y() < 0 && u_lo < u_hi && v_mid >= 0 && v_mid <= height;
      line.u_min = u_lo;
      line.u_max = u_hi;
    }
    out.push_back(line);
  }
  return out;
}

}  // namespace calbench::rigs
