// The simulated twin of a linear-array ultrasound scanner imaging the
// multi-wedge phantom (libcal/ultrasound/phantom.h): RF lines, their
// envelopes and the 8-bit B-mode image, with the ground truth a calibration
// must find.
//
// Frames (mm):
//  * array frame (the acoustic array): origin at the centre of the array's
//    face, x along the array (lateral), y along the beams (axial, into the
//    medium), z = x cross y (elevation).
//  * transducer frame: the probe's tracked body (its checkerboard or tracker
//    body); LinearProbe::T_transducer_array places the array in it (unknown
//    on a real probe: that is what the calibration finds).
//  * image frame: origin at the centre of pixel (0, 0), x along columns (u),
//    y along rows (v, depth), z = x cross y; a pixel (u, v) is the point
//    (u s_u, v s_v, 0) with the TRUE spacings s_u, s_v (ImagingTruth), so
//    p_transducer = T_transducer_image * (u s_u, v s_v, 0): the issue's
//    p_T = u a + v b + t with a = s_u r1, b = s_v r2.
//
// What is modelled, per scan line (one per element position, beams normal
// to the array): a Gaussian-modulated sinusoidal pulse at the centre
// frequency with the given -6 dB bandwidth; Gaussian-beam lateral (fixed
// transmit focus, dynamic receive focus at constant F-number) and elevation
// (fixed lens focus) two-way profiles, so the elevation thickness grows away
// from the elevation focus; face echoes where the beam axis meets each face
// (rough-specular: amplitude R exp(-theta^2 / 2 lobe^2) for the incidence
// angle theta, faded over the beam width at the polygon's edges, spread in
// depth by the face's slope across the lateral and elevation beam widths:
// a face tilted in elevation gives a longer echo, centred on the beam axis's
// intersection); speckle from random point scatterers fixed in the phantom
// frame (counter-based hash of the medium seed and 1 mm cell: the same
// geometry gives the same speckle, a moved probe sees the same scatterers
// from elsewhere); an amplitude shadow behind the first face a line meets;
// frequency-dependent attenuation; electronic noise (keyed to the frame
// index); time-gain compensation; quadrature demodulation with a Gaussian
// low-pass filter for the envelope; scan conversion onto the pixel grid
// (the envelope interpolated linearly in depth, log-compressed, then the
// grey levels interpolated linearly between lines). Echo times use the medium's
// true speed of sound, the scanner maps time to depth with its assumed one,
// so the image's depth scale is off by c_true / c_assumed exactly as on a
// real scanner.
//
// Not modelled: reverberation between probe and faces, refraction at faces,
// side lobes and grating lobes, the echo's frequency downshift with depth,
// beam steering, compounding, the face's own speckle (the spread face echo
// is its ensemble mean), aberration by a layered medium.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "libcal/camera/image.h"
#include "libcal/geometry/rigid_transform.h"
#include "libcal/ultrasound/phantom.h"

namespace calbench::rigs {

// Speed of sound in pure water, m/s, at temperature_c in 0 .. 95 deg C
// (Marczak 1997, "Water as a standard in the measurements of speed of sound
// in liquids", J. Acoust. Soc. Am. 102: 2776, fifth-order polynomial).
// Throws std::invalid_argument outside the range.
double WaterSpeedOfSound(double temperature_c);

// The transducer. Defaults: the needle paper's L14-5 (Ultrasonix, 7.2 MHz,
// 38 mm, 128 elements / lines); the paper gives neither the bandwidth nor
// the elevation lens, so those defaults are typical values for such a probe.
struct LinearProbe {
  double center_frequency_mhz = 7.2;
  double fractional_bandwidth = 0.6;  // -6 dB width of the pulse's spectrum / centre frequency
  double aperture_mm = 38;            // lateral length of the array
  int scan_lines = 128;               // one per element position, pitch aperture / scan_lines
  double depth_mm = 40;               // imaging depth (as the scanner displays it)
  double focus_depth_mm = 20;         // transmit focus
  double f_number = 2;                // active aperture = depth / f_number (transmit at the focus)
  double elevation_aperture_mm = 4;   // element height (typical)
  double elevation_focus_mm = 18;     // fixed elevation lens focus (typical)
  double sampling_frequency_mhz = 40; // RF sampling
  RigidTransform T_transducer_array;  // the array frame in the transducer frame
};

// The scanner's processing and display.
struct ScannerSettings {
  double assumed_speed_of_sound = 1540;  // m/s, maps echo time to depth
  int width = 640;                       // image columns
  int height = 480;                      // image rows
  // Nominal pixel spacing (at the assumed speed of sound), mm. 0 = auto:
  // lateral, the scan lines' span over width - 1 columns (column 0 is the
  // first line, the last column the last line); axial, depth / height.
  // Given explicitly, the image is centred laterally on the array; row 0 is
  // always the array face (depth 0).
  double pixel_spacing_u_mm = 0;
  double pixel_spacing_v_mm = 0;
  // Log compression: grey = 255 (20 log10(envelope) + gain_db + dynamic_range_db) /
  // dynamic_range_db, clamped to 0 .. 255; an envelope of 1 (a perfect
  // reflector at normal incidence, attenuation compensated) is 255.
  double dynamic_range_db = 60;
  double gain_db = 0;
  // Time-gain compensation, dB per cm of (displayed) depth; negative = exactly
  // compensate the medium's round-trip attenuation at the centre frequency.
  double tgc_db_per_cm = -1;
};

// What the probe is imaging.
struct Medium {
  double speed_of_sound = 1540;           // m/s, the true one (e.g. WaterSpeedOfSound(22))
  double attenuation_db_per_cm_mhz = 0.3; // one way
  double scatterer_density_per_mm3 = 10;  // 0 = none (clear water)
  double scatterer_amplitude = 0.005;     // std of each scatterer's reflection amplitude
  double face_reflection = 0.3;           // R of a face at normal incidence (PLA / resin in water)
  double specular_lobe_deg = 30;          // width of the incidence weighting
  double solid_transmission = 0.1;        // amplitude left behind the first face a line meets
  double rf_noise = 2e-4;                 // electronic noise std, before TGC (0 = none)
  std::uint64_t seed = 1;                 // scatterers (medium) and noise (with the frame index)
};

// The two-way Gaussian beam at one depth: amplitude exp(-x^2 / 2 sigma^2).
struct BeamSigmas {
  double lateral_mm = 0;
  double elevation_mm = 0;
};

// The truth a calibration must recover.
struct ImagingTruth {
  RigidTransform T_transducer_image;
  // True pixel spacing: lateral as displayed, axial the displayed one times
  // c_true / c_assumed (the physical depth of a row).
  Eigen::Vector2d pixel_spacing_mm = Eigen::Vector2d::Zero();
  Eigen::Vector2d nominal_pixel_spacing_mm = Eigen::Vector2d::Zero();  // what the scanner reports
  double depth_scale = 1;  // c_true / c_assumed
};

// Where a face's echo truly lies in the image: the intersection of the face
// with the image plane, v = v_at_u0 + slope * u (pixels), over the columns
// [u_min, u_max] where the face is inside the scanned region and the image.
struct FaceLineTruth {
  std::string name;
  bool visible = false;  // a part of the intersection is imaged, and the face faces the probe
  double v_at_u0 = 0;
  double slope = 0;
  double u_min = 0, u_max = 0;
};

// Line-major RF data: sample s of line l is at [l * num_samples + s]; sample
// s is at time s / sampling_frequency after the transmit, i.e. displayed
// depth s * c_assumed / (2 fs).
struct RfLines {
  int num_lines = 0;
  int num_samples = 0;
  double sampling_frequency_mhz = 0;
  double center_frequency_mhz = 0;
  std::vector<float> rf;        // after TGC, as a scanner's RF export
  std::vector<float> envelope;  // demodulated, same layout (linear amplitude)
  float rf_at(int line, int sample) const { return rf[std::size_t(line) * std::size_t(num_samples) + std::size_t(sample)]; }
  float envelope_at(int line, int sample) const {
    return envelope[std::size_t(line) * std::size_t(num_samples) + std::size_t(sample)];
  }
};

// A needle in the medium (the needle paper's water-bath test, issue 15): a
// cylinder of radius radius_mm around the axis point + s direction
// (phantom frame, mm). Its echo is that of reflectors fixed on the needle
// (a rough steel surface: placed by a counter hash of seed and their index
// along the needle, so a moved needle carries its own pattern), spread
// uniformly over its circular cross-section, each imaged like a scatterer
// (elevation and lateral Gaussian beam at its depth, the pulse, attenuation):
// where the needle crosses the image plane it appears as a bright blob as
// wide as the beam there (wider away from the focus), as thick as the
// elevation beam's slice of the tilted needle, with speckle from the
// reflectors' interference. Its centre is the axis's crossing on average
// (the reflectors fill the cross-section); a real solid needle's echo comes
// from its near wall, up to radius / sin(angle to the beam) shallower.
// Not modelled: the needle's shadow and reverberation (comet tail), the
// specular loss of a steep needle.
struct NeedleTarget {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  // on the axis, phantom frame
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // need not be unit
  double radius_mm = 0.65;        // the needle paper's 1.3 mm needle
  double reflection = 0.3;        // RMS amplitude of its cross-section's echo (envelope, cf. face_reflection)
  double reflectors_per_mm = 40;  // along the needle
  std::uint64_t seed = 1;         // its surface pattern
};

// Where a needle's axis truly crosses the image plane (z = 0 of the image
// frame): image-frame mm and pixels at the TRUE spacings.
struct NeedleCrossingTruth {
  bool crosses = false;  // the axis is not parallel to the plane (within 1e-9)
  bool in_image = false;  // ... and the crossing lies inside the scanned image
  Eigen::Vector2d image_mm = Eigen::Vector2d::Zero();
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // (u, v)
  double tilt_rad = 0;  // angle between the needle and the image plane
};

struct BModeFrame {
  RfLines lines;
  ImageU8 image;                     // width x height, log-compressed
  std::vector<FaceLineTruth> faces;  // one per phantom face, in its order
  std::vector<NeedleCrossingTruth> needles;  // one per needle, in its order
};

class BModeTwin {
 public:
  // Throws std::invalid_argument naming the first setting out of range.
  BModeTwin(const LinearProbe& probe, const ScannerSettings& scanner, const Medium& medium);

  // One frame with the transducer at T_phantom_transducer (the caller
  // composes the stage and tracker twins). frame_index keys the electronic
  // noise; the speckle depends only on the geometry and the medium's seed.
  // Throws std::invalid_argument for a pose that is not finite or is
  // translated beyond 1e6 mm (a unit slip).
  // needles: needles in the medium (NeedleTarget), imaged with the
  // phantom; their axes must be finite, directions non-zero, radii in
  // (0, 10] mm and at most 1000 reflectors per mm (std::invalid_argument).
  BModeFrame Render(const Phantom& phantom, const RigidTransform& T_phantom_transducer,
                    std::uint64_t frame_index = 0, const std::vector<NeedleTarget>& needles = {}) const;

  // Where a needle's axis crosses the image plane (what Render puts in
  // BModeFrame::needles).
  NeedleCrossingTruth NeedleCrossing(const NeedleTarget& needle, const RigidTransform& T_phantom_transducer) const;

  // The face lines alone (what Render puts in BModeFrame::faces).
  std::vector<FaceLineTruth> FaceLines(const Phantom& phantom,
                                       const RigidTransform& T_phantom_transducer) const;

  const ImagingTruth& truth() const { return truth_; }
  const LinearProbe& probe() const { return probe_; }
  const ScannerSettings& scanner() const { return scanner_; }
  const Medium& medium() const { return medium_; }

  int num_samples() const { return num_samples_; }
  // Lateral position (array frame x, mm) of scan line l.
  double LineX(double line) const;
  // The image column of scan line l and the image row of RF sample s.
  double ColumnOfLine(double line) const;
  double RowOfSample(double sample) const;
  // The two-way beam at a true depth (mm).
  BeamSigmas BeamAt(double depth_mm) const;
  // The pulse's envelope sigma, mm of true depth (round trip).
  double PulseSigmaMm() const;

 private:
  struct LineScene;
  void AddFaceEchoes(const Phantom& phantom, const RigidTransform& T_array_phantom, LineScene& scene) const;
  void AddScatterers(const RigidTransform& T_array_phantom, LineScene& scene) const;
  void AddNeedleEcho(const NeedleTarget& needle, const RigidTransform& T_array_phantom, LineScene& scene) const;
  // One point reflector at p (array frame) of amplitude a before the
  // elevation beam and attenuation, into every line its lateral beam reaches.
  void AddPointReflector(const Eigen::Vector3d& p, double amplitude, LineScene& scene) const;
  double MaxDepthMm() const;  // true depth of the last RF sample
  void Demodulate(RfLines& lines) const;
  ImageU8 ScanConvert(const RfLines& lines) const;

  LinearProbe probe_;
  ScannerSettings scanner_;
  Medium medium_;
  ImagingTruth truth_;
  int num_samples_ = 0;
  double line_pitch_mm_ = 0;
  double image_x0_mm_ = 0;   // array x of column 0
  double sigma_t_samples_ = 0;
  double lowpass_sigma_samples_ = 0;
  double tgc_db_per_cm_ = 0;
  // Per RF sample (true depth y_s = s c_true / 2 fs).
  std::vector<BeamSigmas> beam_;
  std::vector<float> attenuation_;  // round trip, amplitude
  std::vector<float> tgc_;          // gain, amplitude
  // The pulse at kPulsePhases sub-sample offsets.
  int pulse_half_taps_ = 0;
  std::vector<float> pulse_table_;
  // Scan conversion, separable: per column the line and weight, per row the
  // sample and weight (line < 0: outside the scanned region).
  std::vector<int> column_line_;
  std::vector<float> column_weight_;
  std::vector<int> row_sample_;
  std::vector<float> row_weight_;
};

}  // namespace calbench::rigs
