// Marker shape calibration (Stoll, Ren, Dupont 2012, Section IV-B, eq. 38).
//
// A real marker differs from its design (manufacturing, the acoustic
// response of the ridges, image distortion), which gives systematic errors
// in theta and t. The marker is turned about its shaft through >= 2 full
// turns at a few image locations (x, z) and pitches phi (the paper: pitch
// 30, 45, 60 deg x five points), recording the ridge positions l and the
// roll theta from the rotation axis encoder. Per location:
//
// - method 1: per ridge, the residual l_i - t - f_i(theta) against the
//   nominal shape is fitted by least squares on 1, cos k theta, sin k theta
//   (k = 1 .. K); the corrected shape is the nominal plus that smooth
//   correction, so a designed discontinuity stays where it is (each piece
//   of the design gets the same correction added);
// - method 2: the nominal solve's errors theta^ - theta and t^ - t are
//   fitted as functions of theta^ (what a tracker knows) and subtracted.
//
// t of a sample is the shaft displacement known relative to the location
// (0 when the marker turns in place): the location's own offset along the
// shaft is unknown, so the part of a correction common to every ridge and
// constant over theta (a shift of the whole marker along the shaft, which
// is the marker-to-instrument transform's business) is set to 0 -- unless
// the locations share one offset (ShapeCalibrationOptions::
// shared_shaft_offset).
//
// The order K is chosen per location by cross-validation: one fold per full
// turn when there are >= 2 full turns (a fold held out is a whole turn),
// otherwise 5 interleaved folds of samples; the smallest K whose CV error is
// within one standard error of the best (the one-standard-error rule), so
// noise is not fitted.
//
// Between the locations a correction c (the coefficients) is interpolated by
// eq. (38): c = sum c_m / d_m / sum 1 / d_m, d_m = w |phi - phi_m| +
// ||(x, z) - (x, z)_m||, w in mm per radian; d_m = 0 gives c_m. Eq. (38)
// is applied to what an affine trend over (x, z, w phi), fitted to the c_m
// by least squares (each weighted by the inverse variance of its estimate,
// frames / ridge_noise^2, when the corrections state them), leaves: a weighted mean alone flattens the smooth
// acoustic shift across the image volume, which was the error left after
// correction on the simulated bench (ShapeCalibration::CorrectionAt).
#pragma once

#include <Eigen/Core>

#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "libcal/marker/marker_shape.h"
#include "libcal/marker/pose_solve.h"

namespace calbench {

// Where a calibration recording was taken: image location (x, z) in mm and
// the shaft's pitch phi in radians.
struct MarkerLocation {
  double x = 0;
  double z = 0;
  double phi = 0;
};

// One frame: the encoder's roll theta (rad), the shaft displacement t
// relative to the location (mm), and the n ridge positions (mm); a ridge not
// detected in the frame is NaN.
struct RidgeSample {
  double theta = 0;
  double t = 0;
  Eigen::VectorXd l;
};

// The frames of one location in recording order (the turn count comes from
// the unwrapped encoder angle).
struct LocationRecording {
  MarkerLocation where;
  std::vector<RidgeSample> samples;
};

// How a correction is carried between the calibration locations.
enum class ShapeInterpolation {
  // Eq. (38) as the paper writes it: the inverse-distance weighted mean of
  // the c_m.
  kInverseDistance,
  // An affine trend over (x, z, w phi) fitted to the c_m, plus eq. (38) of
  // what it leaves (CorrectionAt). A weighted mean flattens a smooth
  // location-dependent shift between the locations; the trend follows it.
  // On the simulated bench it halves to quarters the held-out error after
  // correction (README), so it is the default.
  kAffineTrendPlusInverseDistance,
};
// "eq38", "affine-trend+eq38" (the marker-shape document's names).
std::string_view ToString(ShapeInterpolation interpolation);
std::optional<ShapeInterpolation> ShapeInterpolationFromString(std::string_view name);

struct ShapeCalibrationOptions {
  int min_order = 1;  // harmonics K tried: min_order .. max_order
  int max_order = 8;
  // A ridge needs this many detections at a location (and each order's
  // 2K + 1 coefficients are fitted only when every training fold has at
  // least 3 samples per coefficient).
  int min_ridge_samples = 40;
  // w of d_m (mm per radian). The default makes the two terms span the
  // same range over the paper's 15 locations (their (x, z) spread, ~20 mm,
  // over their pitch spread, 30 deg = 0.52 rad). With eq. (38) alone it was
  // the minimum of the held-out error on the simulated marker; with the
  // affine trend the error is flat within 2 % from 1 to 160 mm/rad
  // (shape_calibration_test, README).
  double mm_per_radian = 40;
  ShapeInterpolation interpolation = ShapeInterpolation::kAffineTrendPlusInverseDistance;
  // Robust fit: before the fit, per location, frames a Huber fit of order
  // robust_order leaves beyond chi^2 at 1e-3 (over the ridge noise) are
  // rejected: a wrong ridge combination (a tracker's frame one spacing off)
  // moves a ridge by ~2 mm, which least squares would take in. The ridge
  // noise is ridge_noise_mm, or (NaN) 1.4826 x the median absolute
  // residual of the Huber fit. robust_order < 0 turns it off. Order 3: the
  // error's highest harmonic on the simulated bench (CV's choice there).
  int robust_order = 3;
  int robust_iterations = 10;
  double ridge_noise_mm = std::numeric_limits<double>::quiet_NaN();
  // Whether the samples' t are known relative to one place for all
  // locations: a bench whose robot puts the marker's reference point on
  // each location with the image registration known (the marker bench),
  // where the marker sits at one unknown place on the shaft. Then the part
  // of a correction common to every ridge and constant over theta is kept
  // per location, less its mean over the locations (that one offset, the
  // marker-to-instrument transform's): the imaging's shift of the ridges
  // along the shaft, which changes with depth (on the volume bench +0.1 mm
  // at 35 mm to +0.4 mm at 57 mm), is corrected with the rest. Off (the
  // default, the paper's "subtracting variations in t"): each location's
  // offset along the shaft is its own unknown, set to 0.
  bool shared_shaft_offset = false;
};

// The fitted correction at one location (or interpolated between them).
// Each curve is a Fourier series: a0 in poly[0], cos/sin for k = 1 .. K.
struct LocationCorrection {
  MarkerLocation where;
  // Method 1: added to ridge i of the nominal shape (mm).
  std::vector<RidgeCurve> ridges;
  // Method 2: theta^ - theta (rad) and t^ - t (mm) of the nominal solve, as
  // functions of theta^.
  RidgeCurve theta_error;
  RidgeCurve t_error;
  // The orders chosen by cross-validation and their CV RMS (mm, rad, mm).
  int order = 0, theta_order = 0, t_order = 0;
  double cv_rms = 0, theta_cv_rms = 0, t_cv_rms = 0;
  // The robust fit's residual statistics: frames with a ridge seen, those
  // rejected as outliers, and the ridge noise the cut used (mm; 0 when the
  // robust fit was off or the correction was stored without them).
  int frames = 0, rejected_frames = 0;
  double ridge_noise_mm = 0;
};

// Bad calibration input. what() names the location (its index and x, z,
// phi) and the problem; location() is the index (-1: the set as a whole).
class ShapeCalibrationError : public std::runtime_error {
 public:
  ShapeCalibrationError(int location, const MarkerLocation& where, const std::string& problem);
  explicit ShapeCalibrationError(const std::string& problem);
  int location() const { return location_; }

 private:
  int location_ = -1;
};

class ShapeCalibration {
 public:
  // Fits every location. Throws ShapeCalibrationError for a location that
  // covers less than one full turn, has samples with fewer than n ridges or
  // a ridge with fewer than min_ridge_samples detections, duplicates
  // another location, or when the locations do not span (x, z, phi) (at
  // least 4 not in one plane are needed to interpolate in 3-D).
  static ShapeCalibration Fit(const MarkerShape& nominal, const std::vector<LocationRecording>& recordings,
                              const ShapeCalibrationOptions& options = {});

  // From stored corrections (checked as in Fit for duplicates and span).
  ShapeCalibration(MarkerShape nominal, std::vector<LocationCorrection> corrections, double mm_per_radian,
                   ShapeInterpolation interpolation = ShapeInterpolation::kAffineTrendPlusInverseDistance);

  // Eq. (38) at any location; exactly c_m at a calibration location.
  LocationCorrection CorrectionAt(const MarkerLocation& where) const;
  // Method 1: the nominal shape plus the interpolated correction.
  MarkerShape CorrectedShape(const MarkerLocation& where) const;
  // Method 2: a nominal solve with the interpolated error curves subtracted.
  PoseSolution CorrectPose(const PoseSolution& nominal_solve, const MarkerLocation& where) const;

  // d_m of eq. (38).
  double Distance(const MarkerLocation& a, const MarkerLocation& b) const;

  const MarkerShape& nominal() const { return nominal_; }
  const std::vector<LocationCorrection>& corrections() const { return corrections_; }
  double mm_per_radian() const { return mm_per_radian_; }
  ShapeInterpolation interpolation() const { return interpolation_; }

 private:
  MarkerShape nominal_;
  std::vector<LocationCorrection> corrections_;
  double mm_per_radian_;
  ShapeInterpolation interpolation_;
  // The affine trend of CorrectionAt: the locations' centroid in
  // (x, z, w phi), the least-squares weights (4 x M: intercept and
  // gradients from the c_m) and the hat matrix (M x M: the trend at each
  // location from the c_m).
  Eigen::Vector3d centroid_;
  Eigen::MatrixXd trend_, hat_;
};

// The nominal shape with a smooth correction added to ridge i on every
// piece (so the design's discontinuities are kept).
MarkerShape AddShapeCorrection(const MarkerShape& nominal, const std::vector<RidgeCurve>& correction,
                               std::string name);

}  // namespace calbench
