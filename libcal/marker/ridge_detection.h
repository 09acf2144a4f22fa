// Marker ridge detection on a segmented shaft, the second step of the
// marker tracker (Stoll, Ren, Dupont 2012, Section IV-A): it measures the
// ridge positions l along z_A and solves theta, t (T_A^M of eq. 1).
//
//   1. The slice: the 2-D image in the plane of the shaft axis and the
//      probe's apex (Fig. 2 inset, Fig. 17b), on the side facing the probe.
//      Column c is s = s0 + c * pixel_mm along z_A from frame A's origin;
//      row r is v = v0 + r * pixel_mm from the axis toward the probe (+y_A).
//      Sampled trilinearly from the volume along all the axis in view (at
//      most max_slice_length_mm), so the surface line has the most support.
//   2. Gaussian smoothing (separable, smoothing_sigma_mm).
//   3. The surface contour: per column, the point of highest gradient
//      (grey level rising from the water toward the axis), sub-pixel; a
//      RANSAC line through the contour (GraphLineEstimator) is the sleeve's
//      surface, the contour's rise above it a ridge's height.
//   4. Ridge likelihood: a ridge kernel (a bump of the ridge's width on the
//      surface, zero mean) is scanned along the surface line; its normalised
//      correlation with the equal-sized subregion of the slice at each
//      column is the likelihood. Its local maxima that rise at least
//      min_height_mm above the surface line in the contour are the
//      candidates.
//   5. All n-ridge combinations of the candidates (n = the shape's ridges),
//      in order along the shaft; a combination is kept when each spacing
//      l_{i+1} - l_i and the span l_n - l_1 lie within the shape's range of
//      them over theta (plus spacing_tolerance_mm) and the theta/t solve's
//      residual is at most max_residual_mm. The rest are weighted by
//      their correlation, their height in the surface contour, their
//      distance from the predicted ridges (when tracking), and -- beyond the
//      paper -- the residual of the theta/t solve (a combination the shape
//      cannot produce is unlikely). The best is the marker.
//   6. theta, t by PoseSolver (pose_solve.h, eqs. 9-10).
//   7. Beyond the paper: each chosen ridge measured again along its own
//      curve (lateral_slices): a ridge is a tube around the shaft, so it
//      echoes beside the top line too, in the parallel slice at x_A = d at
//      f_i(theta + asin(d / r)) + t. The kernel's responses of the parallel
//      slices, shifted by those offsets (from the shape at the solved
//      theta), are summed with the central one's and the ridge placed at
//      the sum's maximum; theta, t solved again. The speckle on the sleeve,
//      which decorrelates over a lateral PSF width, averages partly out:
//      on the bench's volumes the per-frame ridge error drops from 0.24 to
//      0.15 mm at 35 mm depth, 0.32 to 0.27 mm at 65 mm
//      (ridge_detection_test's RidgeLocalisationTest).
//
// The axis from PCA (SegmentShaft) runs through the bright voxels, i.e.
// near the shaft's top surface, not its centre: the steel's lower half is
// shadowed. Given the radius of the surface the slice sees
// (surface_radius_mm), the detection first moves the axis in the slice's
// plane to the line surface_radius_mm below the surface echo's peak (a RANSAC
// line through the per-column intensity maximum under the contour; the peak
// of a symmetric PSF is unbiased, the edge is not), then measures the ridges
// along the moved axis, and returns that frame A (refined_frame) -- the one
// theta and t refer to. Without it (NaN) the given frame is kept.
// Across the shaft (x_A) and its turn about y_A the axis is the
// segmentation's (its mirrored-support PCA, shaft_segmentation.h): on the
// robot-chain bench's volumes -0.03 +- 0.07 mm and 3 +- 14 mrad against the
// truth; the refinement here leaves y_A at -0.07 +- 0.03 mm and the turn
// about x_A at -3 +- 5 mrad.
//
// Bad input is a named status, never an exception. Run time is bounded:
// the slice has a bounded size, at most max_candidates candidates enter the
// combinations.
#pragma once

#include <Eigen/Core>

#include <limits>
#include <string>
#include <vector>

#include "libcal/marker/pose_solve.h"
#include "libcal/marker/shaft_segmentation.h"
#include "libcal/ultrasound/volume.h"

namespace calbench {

enum class RidgeStatus {
  kOk,
  kInvalidVolume,       // the volume breaks Volume's invariants (CheckVolume's message)
  kSliceOutsideVolume,  // the axis has too little length inside the volume for the marker
  kNoSurface,           // no surface contour along the shaft (too few columns with an edge)
  kTooFewRidges,        // fewer ridge candidates than the shape has ridges
  kNoValidCombination,  // candidates, but no n of them spaced as the shape allows and fitting it
};
const char* RidgeStatusName(RidgeStatus status);

// The predicted ridge positions (mm along z_A), from the tracker's filter.
struct RidgePrediction {
  Eigen::VectorXd l;
  double sigma_mm = 1.5;        // the prediction's uncertainty (weight of the distance)
  double search_margin_mm = 4;  // candidates are taken in [min l - margin, max l + margin]
};

struct RidgeDetectionOptions {
  double pixel_mm = 0.15;           // slice sampling along and across the axis
  double below_axis_mm = 0.5;       // slice rows from -below_axis_mm ...
  double above_axis_mm = 5;         // ... to +above_axis_mm toward the probe
  double max_slice_length_mm = 80;  // bound on the slice columns
  double smoothing_sigma_mm = 0.25;
  double min_edge_gradient = 8;     // grey levels per mm at the surface contour
  double ridge_width_mm = 0.8;      // the ridge kernel's width (ridge + PSF), along the axis
  double ridge_height_mm = 0.5;     // the ridge's protrusion above the sleeve
  int max_candidates = 12;
  double min_correlation = 0.2;     // a candidate's normalised correlation
  // A candidate must rise this far above the surface line in the contour
  // (speckle on the sleeve correlates but does not protrude). A 0.5 mm
  // tube protrudes 0.4 mm from its groove; the PSF and the smoothing flatten
  // that to 0.2-0.4 mm in the twin's contour where the tube crosses the top
  // line squarely, to ~0.1 mm where it runs steeply along it; speckle bumps
  // on the sleeve stay under ~0.1 mm and the spacing and shape-residual
  // tests reject the rest.
  double min_height_mm = 0.08;
  double spacing_tolerance_mm = 0.6;
  double height_weight = 2;         // per mm of contour height (relative to a correlation of 1)
  double residual_sigma_mm = 0.4;   // shape residual weight: -(residual / sigma)^2 / 2
  double max_residual_mm = 1.0;     // a combination the shape fits worse is refused
  double ambiguity_q_mm = 0.5;      // PoseSolution::Ambiguous(q)
  // The chosen ridges are measured again along their curves (step 7) in
  // this many parallel slices on each side of the central one,
  // lateral_step_mm apart along x_A; 0: the central slice's positions.
  // +-1.6 mm: the upper part of the 3.4 mm sleeve, where its surface still
  // faces the probe (slices beyond 0.9 of the surface's radius are left
  // out); the step, about the lateral PSF's sigma at 35-65 mm depth
  // (0.4-0.7 mm). For ridges that are not tubes along the shape's curves
  // (spots on the top line) set 0.
  int lateral_slices = 4;
  double lateral_step_mm = 0.4;
  // The radius of the surface whose echo the contour follows (the shaft's,
  // or the sleeve's where the slice shows mostly sleeve); NaN: the axis is
  // taken as given.
  double surface_radius_mm = std::numeric_limits<double>::quiet_NaN();
};

struct RidgeCandidate {
  double l = 0;            // mm along z_A
  double correlation = 0;  // the kernel's normalised correlation, -1..1
  double height = 0;       // contour rise above the surface line there, mm
};

// The slice (for a report: Fig. 17b) and what was measured on it.
struct RidgeSlice {
  int columns = 0;
  int rows = 0;
  double pixel_mm = 0;
  double s0 = 0;  // column 0 along z_A, mm
  double v0 = 0;  // row 0 toward the probe, mm
  std::vector<float> pixels;       // smoothed, row-major (rows x columns), 0..255
  std::vector<double> contour;     // per column: surface v (mm), NaN where no edge
  std::vector<double> peak;        // per column: the surface echo's maximum under the edge (mm), NaN
  std::vector<double> likelihood;  // per column: the kernel correlation, NaN off the surface
  std::vector<double> response;    // per column: the kernel's plain (unnormalised) response, NaN off the surface
  double surface_v = 0;            // the surface line at the slice's middle column (mm)
  double surface_slope = 0;        // dv/ds of the surface line

  double ColumnS(int c) const { return s0 + c * pixel_mm; }
  double RowV(int r) const { return v0 + r * pixel_mm; }
};

struct RidgeDetection {
  RidgeStatus status = RidgeStatus::kNoSurface;
  std::string reason;  // empty when ok
  bool ok() const { return status == RidgeStatus::kOk; }

  ShaftFrame frame;          // frame A the ridges are measured in (refined, or the given one)
  double axis_shift_mm = 0; // how far the refinement moved the axis (at the slice's middle), toward +y_A
  Eigen::VectorXd l;        // n ridge positions along z_A (mm), increasing
  PoseSolution pose;        // theta, t, residual, second minimum
  bool ambiguous = false;   // pose.Ambiguous(ambiguity_q_mm)
  double weight = 0;        // the chosen combination's weight
  int combinations = 0;     // combinations that passed the spacing filter
  std::vector<RidgeCandidate> candidates;
  RidgeSlice slice;
};

// frame: from SegmentShaft. prediction may be null (first volume, lost track).
RidgeDetection DetectRidges(const Volume& volume, const ShaftFrame& frame, const PoseSolver& solver,
                            const RidgeDetectionOptions& options = {},
                            const RidgePrediction* prediction = nullptr);

}  // namespace calbench
