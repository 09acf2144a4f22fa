#include "rigs/ultrasound/volume_twin.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <complex>
#include <numbers>
#include <set>
#include <stdexcept>

#include "libcal/io/document_error.h"
#include "rigs/motion/noise.h"

namespace calbench::rigs {
namespace {

constexpr double kPi = std::numbers::pi;
// -6 dB (half amplitude) full width of a Gaussian = 2 sqrt(2 ln 2) sigma.
const double kFwhmPerSigma = 2 * std::sqrt(2 * std::log(2.0));
constexpr double kKernelSupport = 3;   // PSF kernels cut at 3 sigma
constexpr double kSurfaceStepMm = 0.1; // scatterer spacing on the surfaces (< lambda / 2 / 1.8)
// Hash streams of the seeds.
constexpr std::uint64_t kScattererStream = 0x5ca77e13;
constexpr std::uint64_t kNoiseStream = 0x0e1ec7f1;
constexpr std::uint64_t kBackgroundStream = 0xbac6a0d;
// The background texture's period, voxels (powers of two).
constexpr int kTextureX = 64, kTextureY = 32, kTextureZ = 64;

using Complex = std::complex<float>;

void Require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("volume twin: " + what);
}

// A sampled Gaussian exp(-n^2 h^2 / 2 sigma^2), peak 1 (a point scatterer's
// echo amplitude), n = -half .. half.
std::vector<float> GaussianKernel(double sigma_voxels) {
  const int half = std::max(1, int(std::ceil(kKernelSupport * sigma_voxels)));
  std::vector<float> kernel(std::size_t(2 * half + 1));
  for (int n = -half; n <= half; ++n) {
    kernel[std::size_t(n + half)] = float(std::exp(-0.5 * n * n / (sigma_voxels * sigma_voxels)));
  }
  return kernel;
}

// Convolves `count` values spaced `stride` apart (starting at `data`) with
// a symmetric kernel, zero outside. scratch holds a copy of the line.
void ConvolveLine(Complex* data, int count, std::ptrdiff_t stride, const std::vector<float>& kernel,
                  std::vector<Complex>& scratch) {
  const int half = int(kernel.size() / 2);
  scratch.resize(std::size_t(count));
  bool any = false;
  for (int n = 0; n < count; ++n) {
    scratch[std::size_t(n)] = data[n * stride];
    any = any || scratch[std::size_t(n)] != Complex(0, 0);
  }
  if (!any) return;  // most lines of the region hold nothing
  for (int n = 0; n < count; ++n) {
    Complex sum(0, 0);
    const int lo = std::max(0, n - half), hi = std::min(count - 1, n + half);
    for (int m = lo; m <= hi; ++m) sum += kernel[std::size_t(m - n + half)] * scratch[std::size_t(m)];
    data[n * stride] = sum;
  }
}

// Circular convolution of a periodic line (the background texture).
void ConvolvePeriodic(Complex* data, int count, std::ptrdiff_t stride, const std::vector<float>& kernel) {
  const int half = int(kernel.size() / 2);
  std::vector<Complex> copy(static_cast<std::size_t>(count));
  for (int n = 0; n < count; ++n) copy[std::size_t(n)] = data[n * stride];
  for (int n = 0; n < count; ++n) {
    Complex sum(0, 0);
    for (int m = -half; m <= half; ++m) {
      sum += kernel[std::size_t(m + half)] * copy[std::size_t(((n + m) % count + count) % count)];
    }
    data[n * stride] = sum;
  }
}

Eigen::Vector3d Vector3(const JsonNode& node, const std::string& what, double lo, double hi) {
  node.ArraySize(3);
  return {node.At(std::size_t(0)).NumberIn(lo, hi, what), node.At(std::size_t(1)).NumberIn(lo, hi, what),
          node.At(std::size_t(2)).NumberIn(lo, hi, what)};
}

void CheckProbe(const VolumeProbe& p) {
  Require(p.center_frequency_mhz > 0 && p.center_frequency_mhz <= 50, "center frequency must be in (0, 50] MHz");
  Require(p.speed_of_sound >= 1000 && p.speed_of_sound <= 2000, "speed of sound must be 1000 .. 2000 m/s");
  Require(p.depth_mm > 0 && p.depth_mm <= 500, "depth must be in (0, 500] mm");
  Require(p.volume_rate_hz > 0 && p.volume_rate_hz <= 1000, "volume rate must be in (0, 1000] Hz");
  for (int a = 0; a < 3; ++a) Require(p.size[a] >= 2 && p.size[a] <= 2048, "volume size must be 2 .. 2048 voxels a side");
  Require(std::size_t(p.size[0]) * std::size_t(p.size[1]) * std::size_t(p.size[2]) <= kMaxVolumeVoxels,
          "too many voxels");
  Require(p.spacing.allFinite() && (p.spacing.array() > 0).all() && (p.spacing.array() < 10).all(),
          "voxel spacing must be in (0, 10) mm");
  Require(p.apex_im.allFinite() && p.origin_im.allFinite(), "apex and origin must be finite");
  Require(p.lateral_opening_deg > 0 && p.lateral_opening_deg < 180, "lateral opening must be in (0, 180) deg");
  Require(p.elevation_opening_deg > 0 && p.elevation_opening_deg < 180, "elevation opening must be in (0, 180) deg");
  Require(p.axial_fwhm_mm > 0 && p.lateral_near_fwhm_mm > 0 && p.elevation_near_fwhm_mm > 0,
          "PSF widths must be positive");
  Require(p.lateral_aperture_mm > 0 && p.elevation_aperture_mm > 0, "apertures must be positive");
}

void CheckInstrument(const MarkedInstrument& m) {
  Require(m.shaft_radius_mm > 0 && m.shaft_radius_mm < 50, "shaft radius must be in (0, 50) mm");
  Require(m.sleeve_thickness_mm >= 0 && m.sleeve_thickness_mm < 10, "sleeve thickness must be in [0, 10) mm");
  Require(m.ridge_radius_mm > 0 && m.ridge_radius_mm < 10, "ridge radius must be in (0, 10) mm");
  Require(m.ridge_embedding_mm >= 0 && m.ridge_embedding_mm < 2 * m.ridge_radius_mm,
          "ridge embedding must be in [0, ridge diameter)");
  Require(m.shaft_begin_mm < m.shaft_end_mm && m.shaft_end_mm - m.shaft_begin_mm <= 2000,
          "the shaft must run from shaft_begin_mm to a larger shaft_end_mm, at most 2 m");
  const bool default_sleeve = std::isnan(m.sleeve_begin_mm) && std::isnan(m.sleeve_end_mm);
  Require(default_sleeve || (m.sleeve_begin_mm <= m.sleeve_end_mm), "sleeve_begin_mm must be <= sleeve_end_mm");
  const Echogenicity& e = m.echo;
  for (double v : {e.water, e.shaft, e.shaft_diffuse, e.sleeve, e.ridge, e.ridge_diffuse, e.sleeve_transmission}) {
    Require(std::isfinite(v) && v >= 0 && v <= 10, "echogenicities must be in [0, 10]");
  }
}

}  // namespace

VolumeProbe VolumeProbeFromJson(const JsonNode& root) {
  static const std::set<std::string> kMembers = {
      "id", "kind", "units", "description", "notes", "source", "center_frequency_mhz", "speed_of_sound_m_per_s",
      "depth_mm", "volume_rate_hz", "size", "spacing_mm", "apex_im", "origin_im", "lateral_opening_deg",
      "elevation_opening_deg", "psf"};
  root.RequireObject();
  for (const auto& item : root.value().items()) {
    if (!kMembers.contains(item.key())) root.At(item.key()).Fail("unexpected member \"" + item.key() + "\" (a typo?)");
  }
  if (root.At("kind").String() != "volume-transducer") root.At("kind").FailExpected("\"volume-transducer\"");
  if (root.At("units").At("length").String() != "mm") root.At("units").At("length").FailExpected("\"mm\"");
  VolumeProbe p;
  p.id = root.At("id").NonEmptyString();
  p.center_frequency_mhz = root.At("center_frequency_mhz").NumberIn(0.1, 50, "a centre frequency in MHz");
  p.speed_of_sound = root.At("speed_of_sound_m_per_s").NumberIn(1000, 2000, "a speed of sound in m/s");
  p.depth_mm = root.At("depth_mm").NumberIn(1, 500, "an imaging depth in mm");
  p.volume_rate_hz = root.At("volume_rate_hz").NumberIn(0.01, 1000, "a volume rate in Hz");
  const JsonNode size = root.At("size");
  size.ArraySize(3);
  for (std::size_t a = 0; a < 3; ++a) p.size[a] = size.At(a).IntIn(2, 2048, "voxels per side");
  p.spacing = Vector3(root.At("spacing_mm"), "a voxel spacing in mm", 1e-3, 10);
  p.apex_im = Vector3(root.At("apex_im"), "a position in mm", -1e4, 1e4);
  p.origin_im = Vector3(root.At("origin_im"), "a position in mm", -1e4, 1e4);
  p.lateral_opening_deg = root.At("lateral_opening_deg").NumberIn(1, 179, "an opening angle in degrees");
  p.elevation_opening_deg = root.At("elevation_opening_deg").NumberIn(1, 179, "an opening angle in degrees");
  const JsonNode psf = root.At("psf");
  p.axial_fwhm_mm = psf.At("axial_fwhm_mm").NumberIn(0.01, 20, "a PSF width in mm");
  p.lateral_near_fwhm_mm = psf.At("lateral_near_fwhm_mm").NumberIn(0.01, 20, "a PSF width in mm");
  p.elevation_near_fwhm_mm = psf.At("elevation_near_fwhm_mm").NumberIn(0.01, 20, "a PSF width in mm");
  p.lateral_aperture_mm = psf.At("lateral_aperture_mm").NumberIn(0.5, 200, "an aperture in mm");
  p.elevation_aperture_mm = psf.At("elevation_aperture_mm").NumberIn(0.5, 200, "an aperture in mm");
  if (std::size_t(p.size[0]) * std::size_t(p.size[1]) * std::size_t(p.size[2]) > kMaxVolumeVoxels) {
    size.Fail("more than " + std::to_string(kMaxVolumeVoxels) + " voxels");
  }
  return p;
}

VolumeProbe ReadVolumeProbeFile(const std::string& path) {
  const nlohmann::json json = ReadJsonFile(path);
  return VolumeProbeFromJson(JsonNode(json, path));
}

RigidTransform MarkerPoseInImage(const InstrumentMount& mount, const RigidTransform& T_base_wrist) {
  return mount.T_im_base * T_base_wrist * mount.T_wrist_M;
}

VolumeTwin::VolumeTwin(VolumeProbe probe, MarkedInstrument instrument, VolumeScanSettings settings)
    : probe_(std::move(probe)), instrument_(std::move(instrument)), settings_(settings) {
  CheckProbe(probe_);
  CheckInstrument(instrument_);
  Require(settings_.dynamic_range_db > 0 && settings_.dynamic_range_db <= 200, "dynamic range must be in (0, 200] dB");
  Require(std::isfinite(settings_.gain_db) && std::abs(settings_.gain_db) <= 200, "gain must be within +-200 dB");
  Require(std::isfinite(settings_.noise) && settings_.noise >= 0 && settings_.noise <= 10, "noise must be in [0, 10]");
  grid_.size = probe_.size;
  grid_.spacing = probe_.spacing;
  grid_.origin = probe_.origin_im;
  BuildScatterers();
  BuildTextures();
}

Eigen::Vector3d VolumeTwin::PsfSigmas(double z_mm) const {
  const double lambda = probe_.speed_of_sound / (probe_.center_frequency_mhz * 1e3);  // mm
  const double z = std::max(z_mm, 0.0);
  const double lat = lambda * z / probe_.lateral_aperture_mm;
  const double elev = lambda * z / probe_.elevation_aperture_mm;
  return Eigen::Vector3d(std::hypot(probe_.lateral_near_fwhm_mm, lat), std::hypot(probe_.elevation_near_fwhm_mm, elev),
                         probe_.axial_fwhm_mm) /
         kFwhmPerSigma;
}

bool VolumeTwin::InFieldOfView(const Eigen::Vector3d& p_im) const {
  const Eigen::Vector3d d = p_im - probe_.apex_im;
  if (!(d.z() > 0) || d.norm() > probe_.depth_mm) return false;
  const double to_rad = kPi / 180;
  return std::abs(std::atan2(d.x(), d.z())) <= 0.5 * probe_.lateral_opening_deg * to_rad &&
         std::abs(std::atan2(d.y(), d.z())) <= 0.5 * probe_.elevation_opening_deg * to_rad;
}

RigidTransform VolumeTwin::MarkerPose(const Eigen::Vector3d& axis_point_im, const Eigen::Vector3d& axis_direction_im,
                                     double theta) const {
  Require(axis_point_im.allFinite() && axis_direction_im.allFinite() && axis_direction_im.norm() > 0,
          "the axis must be finite with a non-zero direction");
  const Eigen::Vector3d z = axis_direction_im.normalized();
  const Eigen::Vector3d to_apex = probe_.apex_im - axis_point_im;
  const Eigen::Vector3d y = to_apex - z * z.dot(to_apex);
  Require(y.norm() > 1e-6, "the shaft axis passes through the apex: frame A is undefined");
  Eigen::Matrix3d R;
  R << y.normalized().cross(z), y.normalized(), z;
  return RigidTransform(R, axis_point_im) * MarkerTransformInA(theta, 0);
}

Volume VolumeTwin::EmptyVolume() const { return Volume::Zeros(probe_.size, probe_.spacing, probe_.origin_im, probe_.id); }

void VolumeTwin::BuildScatterers() {
  const MarkedInstrument& m = instrument_;
  const Echogenicity& e = m.echo;
  SplitMix random(m.seed ^ KeyedStream(kScattererStream, 0));
  const double h = kSurfaceStepMm;
  const bool default_sleeve = std::isnan(m.sleeve_begin_mm);
  const double sleeve_begin = default_sleeve ? m.shaft_begin_mm : std::max(m.sleeve_begin_mm, m.shaft_begin_mm);
  const double sleeve_end = default_sleeve ? m.shaft_end_mm : std::min(m.sleeve_end_mm, m.shaft_end_mm);
  const bool has_sleeve = m.sleeve_thickness_mm > 0 && sleeve_end > sleeve_begin;
  auto add = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& n, double specular, double diffuse, double area) {
    if (specular == 0 && diffuse == 0) return;
    const double phase = 2 * kPi * random.Uniform();
    const double a = diffuse * std::sqrt(area);
    scatterers_.push_back({p.cast<float>(), n.cast<float>(), float(specular * area), float(a * std::cos(phase)),
                           float(a * std::sin(phase))});
  };
  // A cylinder surface of radius r over [z0, z1]; amplitude per z.
  auto cylinder = [&](double r, double z0, double z1, auto specular_at, double diffuse) {
    const int rings = std::max(1, int(std::ceil((z1 - z0) / h)));
    const int around = std::max(8, int(std::ceil(2 * kPi * r / h)));
    const double dz = (z1 - z0) / rings, area = dz * 2 * kPi * r / around;
    for (int q = 0; q < rings; ++q) {
      const double z = z0 + (q + 0.5) * dz;
      for (int a = 0; a < around; ++a) {
        const double psi = 2 * kPi * (a + 0.5 * (q & 1)) / around;  // staggered rings
        const Eigen::Vector3d n(std::sin(psi), std::cos(psi), 0);
        add(Eigen::Vector3d(r * n.x(), r * n.y(), z), n, specular_at(z), diffuse, area);
      }
    }
  };
  cylinder(
      m.shaft_radius_mm, m.shaft_begin_mm, m.shaft_end_mm,
      [&](double z) { return e.shaft * (has_sleeve && z >= sleeve_begin && z <= sleeve_end ? e.sleeve_transmission : 1); },
      e.shaft_diffuse);
  if (has_sleeve) {
    cylinder(m.SleeveRadius(), sleeve_begin, sleeve_end, [](double) { return 0.0; }, e.sleeve);
  }
  // The ridges: tubes along (r_c sin psi, r_c cos psi, f_i(psi)), the part
  // outside the sleeve.
  if (e.ridge > 0 || e.ridge_diffuse > 0) {
    const double rc = m.RidgeCentreRadius(), rho = m.ridge_radius_mm;
    const int around = std::max(8, int(std::ceil(2 * kPi * rho / h)));
    const double arc = 2 * kPi * rho / around;
    for (const ShapePiece& piece : m.shape.pieces()) {
      for (const RidgeCurve& curve : piece.ridges) {
        double psi = piece.begin;
        while (psi < piece.end) {
          double f, df, d2f;
          curve.Jet(psi, f, df, d2f);
          const Eigen::Vector3d radial(std::sin(psi), std::cos(psi), 0);
          const Eigen::Vector3d tangent(rc * std::cos(psi), -rc * std::sin(psi), df);
          const double speed = tangent.norm();  // mm per radian
          const double dpsi = std::min(h / speed, piece.end - psi);
          const Eigen::Vector3d centre = rc * radial + Eigen::Vector3d(0, 0, f);
          const Eigen::Vector3d b = tangent.normalized().cross(radial).normalized();
          const Eigen::Vector3d r_perp = b.cross(tangent.normalized());  // radial, orthogonal to the tangent
          for (int a = 0; a < around; ++a) {
            const double alpha = 2 * kPi * a / around;
            const Eigen::Vector3d n = std::cos(alpha) * r_perp + std::sin(alpha) * b;
            const Eigen::Vector3d p = centre + rho * n;
            if (std::hypot(p.x(), p.y()) <= m.SleeveRadius()) continue;  // in the groove
            add(p, n, e.ridge, e.ridge_diffuse, arc * speed * dpsi);
          }
          if (!(psi + dpsi > psi)) break;  // the piece's end is within rounding
          psi += dpsi;
        }
      }
    }
  }
  std::sort(scatterers_.begin(), scatterers_.end(),
            [](const Scatterer& a, const Scatterer& b) { return a.p_M.z() < b.p_M.z(); });
}

void VolumeTwin::BuildTextures() {
  const int nz = probe_.size[2];
  kernel_x_.resize(std::size_t(nz));
  kernel_y_.resize(std::size_t(nz));
  specular_norm_.resize(std::size_t(nz));
  diffuse_norm_.resize(std::size_t(nz));
  for (int k = 0; k < nz; ++k) {
    const Eigen::Vector3d s = PsfSigmas(grid_.Position(0, 0, k).z() - probe_.apex_im.z());
    kernel_x_[std::size_t(k)] = GaussianKernel(s.x() / probe_.spacing.x());
    kernel_y_[std::size_t(k)] = GaussianKernel(s.y() / probe_.spacing.y());
    // A specular plane sums its scatterers over the PSF's footprint (2 pi
    // sx sy per unit area); a diffuse one's intensity over pi sx sy.
    specular_norm_[std::size_t(k)] = float(1 / (2 * kPi * s.x() * s.y()));
    diffuse_norm_[std::size_t(k)] = float(1 / std::sqrt(kPi * s.x() * s.y()));
  }
  kernel_z_ = GaussianKernel(PsfSigmas(0).z() / probe_.spacing.z());

  field_of_view_.assign(grid_.voxel_count(), 0);
  for (int k = 0; k < grid_.size[2]; ++k)
    for (int j = 0; j < grid_.size[1]; ++j)
      for (int i = 0; i < grid_.size[0]; ++i) field_of_view_[grid_.Index(i, j, k)] = InFieldOfView(grid_.Position(i, j, k));

  // Electronic noise: a tile of complex Gaussians (E|n|^2 = noise^2) at least
  // as long as the volume, read from an offset keyed to the volume index.
  const std::size_t tile = std::bit_ceil(grid_.voxel_count());
  noise_.resize(2 * tile);
  SplitMix random(settings_.seed ^ KeyedStream(kNoiseStream, 0));
  const double s = settings_.noise / std::sqrt(2.0);
  for (std::size_t n = 0; n < tile; ++n) {
    const auto [x, y] = random.GaussianPair();
    noise_[2 * n] = float(s * x);
    noise_[2 * n + 1] = float(s * y);
  }
  if (instrument_.echo.water > 0) {
    // The background: complex white scatterers blurred with the PSF at
    // mid-depth, periodic, scaled to RMS amplitude 1.
    std::vector<Complex> tex(std::size_t(kTextureX) * kTextureY * kTextureZ);
    SplitMix bg(settings_.seed ^ KeyedStream(kBackgroundStream, 0));
    for (Complex& c : tex) {
      const auto [x, y] = bg.GaussianPair();
      c = Complex(float(x), float(y));
    }
    const Eigen::Vector3d sigma = PsfSigmas(0.5 * probe_.depth_mm).cwiseQuotient(probe_.spacing);
    const auto kx = GaussianKernel(sigma.x()), ky = GaussianKernel(sigma.y()), kz = GaussianKernel(sigma.z());
    for (int k = 0; k < kTextureZ; ++k)
      for (int j = 0; j < kTextureY; ++j) ConvolvePeriodic(&tex[std::size_t(kTextureX) * (j + kTextureY * k)], kTextureX, 1, kx);
    for (int k = 0; k < kTextureZ; ++k)
      for (int i = 0; i < kTextureX; ++i) ConvolvePeriodic(&tex[std::size_t(i + kTextureX * kTextureY * k)], kTextureY, kTextureX, ky);
    for (int j = 0; j < kTextureY; ++j)
      for (int i = 0; i < kTextureX; ++i) ConvolvePeriodic(&tex[std::size_t(i + kTextureX * j)], kTextureZ, kTextureX * kTextureY, kz);
    double power = 0;
    for (const Complex& c : tex) power += std::norm(c);
    const float scale = float(instrument_.echo.water / std::sqrt(power / double(tex.size())));
    background_.resize(2 * tex.size());
    for (std::size_t n = 0; n < tex.size(); ++n) {
      background_[2 * n] = scale * tex[n].real();
      background_[2 * n + 1] = scale * tex[n].imag();
    }
  }
}

VolumeTruth VolumeTwin::Truth(const RigidTransform& T_im_M, std::uint64_t volume_index) const {
  Require(T_im_M.rotation().allFinite() && T_im_M.translation().allFinite() &&
              T_im_M.translation().norm() <= 1e4,
          "the marker pose must be finite and within 10 m (a unit slip?)");
  VolumeTruth truth;
  truth.index = volume_index;
  truth.time_s = double(volume_index) / probe_.volume_rate_hz;
  truth.T_im_M = T_im_M;
  truth.axis_direction_im = T_im_M.rotation().col(2).normalized();
  truth.axis_point_im = T_im_M.translation();
  const std::optional<RigidTransform> A =
      ShaftFrameA(grid_, probe_.apex_im, truth.axis_point_im, truth.axis_direction_im);
  if (!A) return truth;
  truth.T_im_A = *A;
  truth.axis_point_im = A->translation();
  const RollShift rs = MarkerRollShift(A->inverse() * T_im_M);
  truth.theta = rs.theta;
  truth.t = rs.t;
  // The shaft is in view if its segment overlaps the axis's chord of the box.
  const std::optional<Eigen::Vector3d> exit = LineEntry(grid_, truth.axis_point_im, -truth.axis_direction_im);
  const double z_in = truth.axis_direction_im.dot(A->translation() - T_im_M.translation());
  const double z_out = truth.axis_direction_im.dot(*exit - T_im_M.translation());
  truth.shaft_in_view = z_out >= instrument_.shaft_begin_mm && z_in <= instrument_.shaft_end_mm;
  const Eigen::VectorXd f = instrument_.shape.Value(truth.theta);
  const double rc = instrument_.RidgeCentreRadius();
  truth.ridge_positions = f.array() + truth.t;
  truth.marker_in_view = truth.shaft_in_view;
  for (int i = 0; i < f.size(); ++i) {
    const Eigen::Vector3d p = *A * Eigen::Vector3d(0, rc, truth.ridge_positions[i]);
    truth.ridges_im.push_back(p);
    const bool visible = truth.shaft_in_view && grid_.Contains(p) && InFieldOfView(p);
    truth.ridge_visible.push_back(visible);
    truth.marker_in_view = truth.marker_in_view && visible;
  }
  return truth;
}

SimulatedVolume VolumeTwin::Render(const SimRobot& robot, const InstrumentMount& mount,
                                   std::uint64_t volume_index) const {
  return Render(MarkerPoseInImage(mount, robot.true_T_base_wrist()), volume_index);
}

SimulatedVolume VolumeTwin::Render(const RigidTransform& T_im_M, std::uint64_t volume_index) const {
  SimulatedVolume out{EmptyVolume(), Truth(T_im_M, volume_index)};
  const Volume& grid = grid_;
  const int nx = grid.size[0], ny = grid.size[1], nz = grid.size[2];

  // 1. The instrument's scatterers near the volume, in voxel coordinates,
  //    with their complex echo (specular + diffuse, round-trip phase).
  const int pad_x = int(kernel_x_.back().size() / 2) + 1, pad_y = int(kernel_y_.back().size() / 2) + 1;
  const int pad_z = int(kernel_z_.size() / 2) + 1;
  const Eigen::Vector3d pad_mm = Eigen::Vector3d(pad_x, pad_y, pad_z).cwiseProduct(grid.spacing);
  const Eigen::Vector3d lower = grid.lower_corner() - pad_mm, upper = grid.upper_corner() + pad_mm;
  const double reach = instrument_.RidgeCentreRadius() + instrument_.ridge_radius_mm;
  const Eigen::Vector3d d = out.truth.axis_direction_im;
  const auto in = LineBoxEntry(lower - Eigen::Vector3d::Constant(reach), upper + Eigen::Vector3d::Constant(reach),
                               T_im_M.translation(), d);
  struct Splat {
    Eigen::Vector3f v;
    Complex c;
  };
  std::vector<Splat> splats;
  if (in) {
    const auto exit = LineBoxEntry(lower - Eigen::Vector3d::Constant(reach), upper + Eigen::Vector3d::Constant(reach),
                                   T_im_M.translation(), -d);
    const double z0 = d.dot(*in - T_im_M.translation()) - reach, z1 = d.dot(*exit - T_im_M.translation()) + reach;
    const auto first = std::lower_bound(scatterers_.begin(), scatterers_.end(), z0,
                                        [](const Scatterer& s, double z) { return s.p_M.z() < z; });
    const Eigen::Matrix3f R = T_im_M.rotation().cast<float>();
    const Eigen::Vector3f t = T_im_M.translation().cast<float>();
    const Eigen::Vector3f apex = probe_.apex_im.cast<float>();
    const Eigen::Vector3f apex_M = (T_im_M.inverse() * probe_.apex_im).cast<float>();
    const Eigen::Vector3f origin = grid.origin.cast<float>();
    const Eigen::Vector3f inv_spacing = grid.spacing.cwiseInverse().cast<float>();
    const float two_k = float(4 * kPi * probe_.center_frequency_mhz * 1e3 / probe_.speed_of_sound);  // rad / mm
    const float r_shadow2 = float(instrument_.shaft_radius_mm * instrument_.shaft_radius_mm) * 0.999f;
    for (auto s = first; s != scatterers_.end() && s->p_M.z() <= z1; ++s) {
      const Eigen::Vector3f p = R * s->p_M + t;
      if ((p.array() < lower.cast<float>().array()).any() || (p.array() > upper.cast<float>().array()).any()) continue;
      // Facing the apex, and not behind the steel core.
      const Eigen::Vector3f u = apex_M - s->p_M;
      if (s->n_M.dot(u) <= 0) continue;
      const float ux = u.x(), uy = u.y(), qx = s->p_M.x(), qy = s->p_M.y();
      const float uu = ux * ux + uy * uy;
      if (uu > 0) {
        const float tc = -(qx * ux + qy * uy) / uu;
        const float cx = qx + tc * ux, cy = qy + tc * uy;
        if (tc > 0 && cx * cx + cy * cy < r_shadow2) continue;
      }
      const Eigen::Vector3f v = (p - origin).cwiseProduct(inv_spacing);
      const int k = std::clamp(int(std::lround(v.z())), 0, nz - 1);
      const Complex material(s->specular * specular_norm_[std::size_t(k)] + s->diffuse_re * diffuse_norm_[std::size_t(k)],
                             s->diffuse_im * diffuse_norm_[std::size_t(k)]);
      const float phase = -two_k * (p - apex).norm();
      splats.push_back({v, material * Complex(std::cos(phase), std::sin(phase))});
    }
  }

  // 2. Splat them trilinearly into a padded region around them, then blur
  //    with the PSF: x and y with the width of each slice's depth, z constant.
  std::array<int, 3> lo{nx, ny, nz}, hi{-1, -1, -1};
  for (const Splat& s : splats) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], int(std::floor(s.v[a])));
      hi[a] = std::max(hi[a], int(std::floor(s.v[a])) + 1);
    }
  }
  // The region may reach a kernel's half-width beyond the grid: scatterers
  // just outside still blur into it.
  const std::array<int, 3> pads{pad_x, pad_y, pad_z};
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::max(lo[a] - pads[a], -pads[a]);
    hi[a] = std::min(hi[a] + pads[a], grid.size[a] - 1 + pads[a]);
  }
  const bool has_region = !splats.empty() && lo[0] <= hi[0] && lo[1] <= hi[1] && lo[2] <= hi[2];
  const int rx = has_region ? hi[0] - lo[0] + 1 : 0, ry = has_region ? hi[1] - lo[1] + 1 : 0,
            rz = has_region ? hi[2] - lo[2] + 1 : 0;
  std::vector<Complex> field(std::size_t(rx) * std::size_t(ry) * std::size_t(rz));
  auto cell = [&](int i, int j, int k) -> Complex& {
    return field[std::size_t(i - lo[0]) + std::size_t(rx) * (std::size_t(j - lo[1]) + std::size_t(ry) * std::size_t(k - lo[2]))];
  };
  if (has_region) {
    for (const Splat& s : splats) {
      const int i0 = int(std::floor(s.v.x())), j0 = int(std::floor(s.v.y())), k0 = int(std::floor(s.v.z()));
      const float fx = s.v.x() - float(i0), fy = s.v.y() - float(j0), fz = s.v.z() - float(k0);
      for (int dk = 0; dk < 2; ++dk) {
        const int k = k0 + dk;
        if (k < lo[2] || k > hi[2]) continue;
        const float wz = dk ? fz : 1 - fz;
        for (int dj = 0; dj < 2; ++dj) {
          const int j = j0 + dj;
          if (j < lo[1] || j > hi[1]) continue;
          const float wy = dj ? fy : 1 - fy;
          for (int di = 0; di < 2; ++di) {
            const int i = i0 + di;
            if (i < lo[0] || i > hi[0]) continue;
            cell(i, j, k) += (wz * wy * (di ? fx : 1 - fx)) * s.c;
          }
        }
      }
    }
    std::vector<Complex> scratch;
    for (int k = lo[2]; k <= hi[2]; ++k) {
      const std::size_t slice = std::size_t(std::clamp(k, 0, nz - 1));
      for (int j = lo[1]; j <= hi[1]; ++j) ConvolveLine(&cell(lo[0], j, k), rx, 1, kernel_x_[slice], scratch);
      for (int i = lo[0]; i <= hi[0]; ++i) ConvolveLine(&cell(i, lo[1], k), ry, rx, kernel_y_[slice], scratch);
    }
    for (int j = lo[1]; j <= hi[1]; ++j)
      for (int i = lo[0]; i <= hi[0]; ++i) ConvolveLine(&cell(i, j, lo[2]), rz, std::ptrdiff_t(rx) * ry, kernel_z_, scratch);
  }

  // 3. Add the background and the noise, log-compress, mask the field of view.
  const std::size_t mask = noise_.size() / 2 - 1;
  const std::size_t offset = std::size_t(Mix64(settings_.seed ^ KeyedStream(kNoiseStream, volume_index + 1))) & mask;
  const float grey_per_db = float(255 / settings_.dynamic_range_db);
  const float db_offset = float(settings_.gain_db + settings_.dynamic_range_db);
  const bool background = !background_.empty();
  std::vector<float>& data = out.volume.data;
  for (int k = 0; k < nz; ++k) {
    for (int j = 0; j < ny; ++j) {
      const bool row_in_region = has_region && k >= lo[2] && k <= hi[2] && j >= lo[1] && j <= hi[1];
      for (int i = 0; i < nx; ++i) {
        const std::size_t v = grid.Index(i, j, k);
        if (!field_of_view_[v]) continue;
        const std::size_t n = (v + offset) & mask;
        Complex c(noise_[2 * n], noise_[2 * n + 1]);
        if (background) {
          const std::size_t b = std::size_t(i & (kTextureX - 1)) +
                                std::size_t(kTextureX) * (std::size_t(j & (kTextureY - 1)) +
                                                          std::size_t(kTextureY) * std::size_t(k & (kTextureZ - 1)));
          c += Complex(background_[2 * b], background_[2 * b + 1]);
        }
        if (row_in_region && i >= lo[0] && i <= hi[0]) c += cell(i, j, k);
        const float power = std::norm(c);
        if (power <= 0) continue;
        const float grey = grey_per_db * (10 * std::log10(power) + db_offset);
        data[v] = std::clamp(grey, 0.f, 255.f);
      }
    }
  }
  return out;
}

}  // namespace calbench::rigs
