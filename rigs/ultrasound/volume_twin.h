// The simulated twin of a 3-D (matrix-array) ultrasound probe imaging an
// instrument in a water tank: the marker paper's set-up (Stoll, Ren, Dupont,
// IEEE TMI 2012, Section IV; Philips Sonos 7500 x4, 4 MHz, 5 cm depth,
// scan-converted volumes of 0.301 x 0.386 x 0.314 mm voxels at 20 volumes/s;
// fixtures/transducers/x4-volume.json). The instrument is a straight
// cylindrical shaft carrying the marker sleeve and its ridges (a
// MarkerShape, libcal/marker/marker_shape.h).
//
// Frames (mm, radians; T_a_b maps b points into a):
//  * im, the image frame (the paper's Fig. 2): x lateral, y elevational, z
//    depth away from the probe face. The twin puts its origin at the apex of
//    the scanned pyramid (VolumeProbe::apex_im, the centre of the probe
//    face); the volume's voxel (0, 0, 0) is at Volume::origin.
//  * M, the marker's body frame: z_M on the shaft axis pointing to the
//    instrument tip, origin on the axis where the marker shape's f is
//    measured from, y_M the sleeve direction of circumferential angle
//    psi = 0. The sleeve surface line at angle psi is the set of points
//    (r sin psi, r cos psi, z); ridge i crosses it at z = f_i(psi). So ridge
//    i is the curve (r_c sin psi, r_c cos psi, f_i(psi)), psi in [0, 2 pi),
//    r_c = the ridge centre's radius (sleeve outer radius + ridge radius
//    minus the embedding, MarkedInstrument::RidgeCentreRadius()).
//  * A, the paper's intermediate frame: z_A = z_M (the shaft axis, to the
//    tip); y_A in the plane of z_A and the volume's apex, pointing from the
//    axis towards the apex (the instrument's "top", the surface that faces
//    the probe, is at +y_A); x_A = y_A x z_A; origin where the axis enters
//    the volume (libcal/ultrasound/volume.h LineEntry: the box of voxel
//    centres, going along +z_A). calbench::ShaftFrameA computes it.
//  * T_A_M(theta, t) = RotZ(theta) with translation (0, 0, t): theta is the
//    marker's roll about the shaft, t its shift along it (eq. 1, 2). The top
//    line (0, r, z)_A is the sleeve line psi = theta, so the ridges seen on
//    the top surface lie at z_A = l_i = f_i(theta) + t (eq. 2).
//  * The robot (rigs/motion/robot.h) holds the instrument: T_im_M =
//    T_im_base * T_base_wrist * T_wrist_M (eq. 39 with the probe fixed to
//    the robot base, eq. 40's T_im^R).
//
// What is modelled: each material's surface as random point scatterers
// fixed in the instrument (so the speckle moves with it), summed coherently
// (complex baseband: amplitude, the round-trip phase 2 k range, a random
// roughness phase for the diffuse sleeve and ridges, none for the smooth
// steel, whose echo therefore fades when its surface is tilted away from the
// beam) and blurred with a separable Gaussian point-spread function: axial
// width constant (the pulse), lateral and elevational widths growing with
// depth (diffraction, lambda z / aperture); the half of each surface facing
// away from the apex is shadowed (the steel shaft stops the beam); electronic
// noise (complex Gaussian, keyed to the volume index); an optional uniform
// background scatterer level (0 = clear water), from a precomputed speckle
// texture; log compression to 0 .. 255; voxels outside the probe's field of
// view (a pyramid of the given opening angles from the apex, to the imaging
// depth) are 0.
//
// A ridge's echo comes from the part of its tube that faces the probe, so
// its image lies up to ridge_radius_mm off the centre line the truth gives
// (an acoustic shift of the kind the paper's shape calibration absorbs).
//
// Not modelled: reverberation inside the tube and the comet-tail artefact,
// side lobes, refraction, attenuation (water), beam steering's effect on the
// PSF direction (the PSF's axes are the volume's), the scanner's
// interpolation between sparse scan lines.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "libcal/marker/marker_shape.h"
#include "libcal/ultrasound/volume.h"
#include "rigs/motion/robot.h"

namespace calbench {
class JsonNode;
}

namespace calbench::rigs {

// The probe and its scan conversion (fixtures/transducers/x4-volume.json).
struct VolumeProbe {
  std::string id = "x4-volume";
  double center_frequency_mhz = 4;
  double speed_of_sound = 1480;   // m/s, water at ~20 C (the scanner assumes it; no depth scale error modelled)
  double depth_mm = 50;           // imaging depth (range from the apex)
  double volume_rate_hz = 20;
  std::array<int, 3> size{128, 48, 160};                  // voxels x, y, z
  Eigen::Vector3d spacing{0.301, 0.386, 0.314};           // mm
  Eigen::Vector3d apex_im = Eigen::Vector3d::Zero();      // the pyramid's apex (the face centre)
  // Voxel (0, 0, 0)'s centre in im. The fixture gives it; default: the
  // volume centred laterally and elevationally on the apex, z from 0.
  Eigen::Vector3d origin_im{-0.5 * 127 * 0.301, -0.5 * 47 * 0.386, 0};
  double lateral_opening_deg = 60;    // full angle of the pyramid in the x-z plane
  double elevation_opening_deg = 30;  // full angle in the y-z plane
  // The two-way point-spread function's full widths at half maximum:
  // axial constant; lateral / elevational sqrt(near^2 + (lambda z / D)^2)
  // with lambda = c / f and D the aperture along that axis.
  double axial_fwhm_mm = 0.6;
  double lateral_near_fwhm_mm = 0.5;
  double elevation_near_fwhm_mm = 0.6;
  double lateral_aperture_mm = 16;
  double elevation_aperture_mm = 10;
};
// Reads a fixture (fixtures/transducers/x4-volume*.json). Errors are
// DocumentError naming the file and the key.
VolumeProbe VolumeProbeFromJson(const JsonNode& root);
VolumeProbe ReadVolumeProbeFile(const std::string& path);

// Echogenicity. A smooth (specular) surface's value is its reflection
// coefficient: a plane of it at normal incidence echoes with that amplitude;
// a rough (diffuse) surface's is the RMS amplitude of its speckle. Relative
// to the steel shaft (1); water's is the background's RMS amplitude per
// voxel (0 = clear water).
struct Echogenicity {
  double water = 0;
  double shaft = 1;              // stainless steel, specular
  double shaft_diffuse = 0.05;   // its residual roughness
  double sleeve = 0.2;           // heat-shrink plastic, diffuse
  double ridge = 0.8;            // the glued tubes: smooth, specular (a tube always has a
                                 // part facing the probe, so it stays bright when the shaft is pitched)
  double ridge_diffuse = 0.2;
  double sleeve_transmission = 0.5;  // two-way amplitude of the steel's echo through the sleeve
};

// The instrument in frame M (see above). The shaft runs from z_M =
// shaft_begin_mm (proximal, at the robot) to shaft_end_mm (the tip); the
// plastic sleeve covers [sleeve_begin_mm, sleeve_end_mm] (default, NaN: the
// whole shaft, as the paper's heat-shrink covering). The ridges are tubes
// of ridge_radius_mm along the marker shape's curves, sunk
// ridge_embedding_mm into the sleeve; at a jump of a discontinuous shape the
// ridge simply ends (no connecting segment is modelled).
struct MarkedInstrument {
  MarkerShape shape;          // the TRUE shape (with any manufacturing error)
  double shaft_radius_mm = 1.5;       // the paper's 3 mm tube
  double sleeve_thickness_mm = 0.2;   // heat-shrink
  double ridge_radius_mm = 0.25;      // 0.5 mm tubes
  double ridge_embedding_mm = 0.1;    // how deep the tube sits in its groove
  double shaft_begin_mm = -150;
  double shaft_end_mm = 20;
  double sleeve_begin_mm = std::numeric_limits<double>::quiet_NaN();
  double sleeve_end_mm = std::numeric_limits<double>::quiet_NaN();
  Echogenicity echo;
  std::uint64_t seed = 1;             // the scatterers' amplitudes and roughness phases

  double SleeveRadius() const { return shaft_radius_mm + sleeve_thickness_mm; }
  double RidgeCentreRadius() const { return SleeveRadius() + ridge_radius_mm - ridge_embedding_mm; }
};

// The scanner's processing.
struct VolumeScanSettings {
  double gain_db = 0;            // an echo amplitude 1 (steel at normal incidence, one PSF) is 0 dB
  double dynamic_range_db = 50;  // grey = 255 (20 log10 a + gain + range) / range, clamped
  double noise = 0.004;          // electronic noise: complex Gaussian std per voxel (amplitude units)
  std::uint64_t seed = 1;        // noise (with the volume index) and the background texture
};

// The truth of one volume.
struct VolumeTruth {
  std::uint64_t index = 0;
  double time_s = 0;                 // index / volume rate
  RigidTransform T_im_M;             // the marker (always given)
  Eigen::Vector3d axis_point_im = Eigen::Vector3d::Zero();      // frame A's origin if shaft_in_view, else M's
  Eigen::Vector3d axis_direction_im = Eigen::Vector3d::UnitZ(); // z_M, unit, to the tip
  // The shaft (between its ends) crosses the volume box. T_im_A, theta
  // (wrapped to [0, 2 pi)) and t are set whenever the axis line meets the
  // box (frame A exists); otherwise they and the ridge vectors are empty /
  // identity and marker_in_view is false.
  bool shaft_in_view = false;
  RigidTransform T_im_A;
  double theta = 0;
  double t = 0;
  // Per ridge of the shape, in its order: l_i = f_i(theta) + t (mm along
  // z_A), the ridge's centre on the top line in im (A: (0, r_c, l_i)), and
  // whether that point is inside the field of view and the volume.
  Eigen::VectorXd ridge_positions;
  std::vector<Eigen::Vector3d> ridges_im;
  std::vector<bool> ridge_visible;
  // Every ridge visible: the tracker can measure the marker.
  bool marker_in_view = false;
};

struct SimulatedVolume {
  Volume volume;
  VolumeTruth truth;
};

// How the robot holds the instrument (eq. 39, 40).
struct InstrumentMount {
  RigidTransform T_im_base;   // the robot base in the image frame (probe fixed to the base)
  RigidTransform T_wrist_M;   // the marker in the robot wrist frame
};
RigidTransform MarkerPoseInImage(const InstrumentMount& mount, const RigidTransform& T_base_wrist);

class VolumeTwin {
 public:
  // Throws std::invalid_argument naming the first setting out of range.
  VolumeTwin(VolumeProbe probe, MarkedInstrument instrument, VolumeScanSettings settings = {});

  // One volume with the marker at T_im_M. volume_index keys the noise and
  // the time stamp; the instrument's speckle depends only on its pose.
  // Throws std::invalid_argument for a non-finite pose or one translated
  // beyond 1e4 mm (a unit slip).
  SimulatedVolume Render(const RigidTransform& T_im_M, std::uint64_t volume_index = 0) const;
  // The same with the instrument held by the robot at its TRUE wrist pose.
  SimulatedVolume Render(const SimRobot& robot, const InstrumentMount& mount, std::uint64_t volume_index = 0) const;
  // The truth alone (what Render puts in SimulatedVolume::truth).
  VolumeTruth Truth(const RigidTransform& T_im_M, std::uint64_t volume_index = 0) const;

  // The marker pose with M's origin at axis_point_im, z_M along
  // axis_direction_im (to the tip) and roll theta as the truth reports it
  // (T_im_M = T_im_A RotZ(theta) shifted along the axis): a way to place
  // the instrument by the quantities a tracker measures. Throws
  // std::invalid_argument if the axis passes through the apex.
  RigidTransform MarkerPose(const Eigen::Vector3d& axis_point_im, const Eigen::Vector3d& axis_direction_im,
                            double theta) const;

  // The voxel grid (all zeros).
  Volume EmptyVolume() const;
  // Inside the scanned pyramid (apex, opening angles, range <= depth).
  bool InFieldOfView(const Eigen::Vector3d& p_im) const;
  // The PSF's Gaussian sigmas (x, y, z; mm) at depth z_mm below the apex.
  Eigen::Vector3d PsfSigmas(double z_mm) const;

  const VolumeProbe& probe() const { return probe_; }
  const MarkedInstrument& instrument() const { return instrument_; }
  const VolumeScanSettings& settings() const { return settings_; }

 private:
  // A point scatterer on a surface of the instrument, frame M: position,
  // outward unit normal, the specular part of its amplitude (reflection
  // coefficient times its area, coherent) and the diffuse part (RMS
  // amplitude times sqrt(area), with its random roughness phase).
  struct Scatterer {
    Eigen::Vector3f p_M;
    Eigen::Vector3f n_M;
    float specular = 0;
    float diffuse_re = 0;
    float diffuse_im = 0;
  };
  void BuildScatterers();
  void BuildTextures();

  VolumeProbe probe_;
  MarkedInstrument instrument_;
  VolumeScanSettings settings_;
  Volume grid_;                               // the voxel grid's geometry (no data)
  std::vector<Scatterer> scatterers_;         // in frame M, sorted by z_M
  std::vector<std::uint8_t> field_of_view_;   // per voxel
  // Per z slice: the 1-D PSF kernels along x and y (half-widths 3 sigma),
  // and the amplitude normalisations of a specular and a diffuse scatterer.
  std::vector<std::vector<float>> kernel_x_, kernel_y_;
  std::vector<float> kernel_z_;
  std::vector<float> specular_norm_, diffuse_norm_;
  std::vector<float> background_;             // complex periodic texture, re/im interleaved
  std::vector<float> noise_;                  // complex noise (std settings.noise), re/im interleaved
};

}  // namespace calbench::rigs
