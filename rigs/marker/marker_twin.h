// The twin of a passive echogenic marker (Stoll, Ren, Dupont 2012) on a
// shape-calibration bench (issue 12, point 5), and the measurement model
// that turns it into ridge positions.
//
// The true marker is its design plus
// - a smooth manufacturing error per ridge (harmonics 1-3 of the roll theta,
//   peak manufacturing_peak_mm over the turn): half of it common to all
//   ridges (a sleeve tilted or off-centre on the shaft moves every ridge
//   along it as the marker turns), half each ridge's own;
// - a smooth location-dependent acoustic shift (the ridges' echo centre
//   moves with the beam angle and depth): per ridge a first harmonic of
//   theta scaled by a field over the image volume (x, z, phi): the curves
//   peak at acoustic_peak_mm, the field is within [-1, 1] over x in
//   [-25, 25], z in [20, 80] mm, phi in [20, 70] deg (0.97 at its largest
//   corner), 0 at the volume's centre and nearly affine.
// Neither has a part common to all ridges and constant over theta: that is
// a shift of the whole marker along the shaft, which the marker-to-instrument
// transform holds, not the shape.
//
// Millimetres and radians.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "libcal/marker/marker_shape.h"
#include "libcal/marker/shape_calibration.h"
#include "rigs/motion/device.h"

namespace calbench::rigs {

struct MarkerTwinConfig {
  uint64_t seed = 7;                   // draws the manufacturing and acoustic errors
  double manufacturing_peak_mm = 0.3;  // max over the turn and the ridges
  double acoustic_peak_mm = 0.2;       // max over the turn, the ridges and the image volume
};

class MarkerTwin {
 public:
  // Throws std::invalid_argument for a negative peak.
  MarkerTwin(MarkerShape design, MarkerTwinConfig config = {});

  const MarkerShape& design() const { return design_; }
  const MarkerTwinConfig& config() const { return config_; }
  // The manufactured marker: the design plus the manufacturing error
  // (AddShapeCorrection, so a designed discontinuity stays where it is).
  // What a volume twin draws.
  const MarkerShape& TrueShape() const { return true_shape_; }
  // The manufacturing error alone, ridge i as a Fourier series (mm).
  const std::vector<RidgeCurve>& ManufacturingError() const { return manufacturing_; }

  // The acoustic shift of every ridge at a location and roll (mm).
  Eigen::VectorXd AcousticShift(const MarkerLocation& where, double theta) const;
  // The shape error a perfect measurement sees at a location: true shape
  // plus acoustic shift minus the design (mm).
  Eigen::VectorXd ShapeError(const MarkerLocation& where, double theta) const;
  // The ridge positions a noiseless measurement gives: f_true(theta) +
  // acoustic shift + t (eq. 2).
  Eigen::VectorXd TrueRidges(const MarkerLocation& where, double theta, double t) const;

  // The smooth field over the image volume that scales the acoustic shift.
  static double AcousticField(const MarkerLocation& where);

 private:
  MarkerShape design_;
  MarkerTwinConfig config_;
  std::vector<RidgeCurve> manufacturing_, shift_;
  MarkerShape true_shape_;
};

// One frame's ridge positions along the shaft axis as the tracker measures
// it (mm; NaN = ridge not detected).
struct RidgeObservation {
  Eigen::VectorXd l;
};

// The measurement model: where the ridges of a marker at true location
// `where`, true roll true_theta and true shaft displacement true_t are seen.
// key identifies the frame (a protocol step and frame index): a simulated
// source draws its noise from it, so a resumed run sees the same noise.
// A Device, so that an absent source fails at configure() and one that
// stops answering throws DeviceError naming itself. The ridge-level model
// below (SimRidgeSource) stands for the volume tracker (render a 3-D volume,
// segment the shaft, detect the ridges), which can replace it behind this
// interface.
class RidgeSource : public Device {
 public:
  using Device::Device;
  virtual RidgeObservation Observe(const MarkerLocation& where, double true_theta, double true_t,
                                   uint64_t key) = 0;
  // The ridge noise (1 sigma, mm) a recording states for this source.
  virtual double stated_ridge_noise_mm() const = 0;
  // A source that measures a turn as a whole (VolumeRidgeSource tracks the
  // volumes it acquired in Observe) measures here: the protocol calls it
  // after a location's last frame with that location's frames (the
  // encoder's theta and t, l as Observe gave them) and records what it
  // leaves. The default keeps Observe's frames. Throws DeviceError naming
  // the source when the frames are not the ones it observed.
  virtual void FinishTurn(LocationRecording& recording) { (void)recording; }
};

struct SimRidgeSourceConfig {
  double ridge_noise_mm = 0.1;  // delta l: 1 sigma per ridge and frame, independent
  // The tracker's error in the shaft axis direction (rad, 1 sigma per
  // component orthogonal to the shaft, per frame). The ridges are measured
  // along the estimated axis u^ = u + d (d orthogonal to u); a ridge point
  // p_i = c + l_i u + rho r (r the radial unit vector towards the
  // transducer: every ridge echo seen is on the side facing it) projects to
  //   l^_i = (p_i - c) . u^ / |u^| = l_i cos|d| + rho d_r,
  // so the axis noise shifts all ridges alike by rho d_r (an error in t, not
  // in theta, to first order) and scales them by cos|d| (second order).
  double axis_noise_rad = 0.01;
  double sleeve_radius_mm = 1.2;  // rho
  double dropout = 0;             // probability a ridge is not detected in a frame
  uint64_t seed = 1;
  // Faults: configure() fails (the source is missing); after this many
  // frames every Observe throws "stopped answering" (0 = never).
  bool absent = false;
  int stop_answering_after = 0;
};

class SimRidgeSource final : public RidgeSource {
 public:
  SimRidgeSource(std::string name, std::shared_ptr<const MarkerTwin> twin, SimRidgeSourceConfig config);
  RidgeObservation Observe(const MarkerLocation& where, double true_theta, double true_t, uint64_t key) override;
  double stated_ridge_noise_mm() const override { return config_.ridge_noise_mm; }
  const SimRidgeSourceConfig& config() const { return config_; }

 private:
  void on_configure() override;

  std::shared_ptr<const MarkerTwin> twin_;
  SimRidgeSourceConfig config_;
  int answered_ = 0;
};

}  // namespace calbench::rigs
