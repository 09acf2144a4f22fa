// Projection uncertainty of a solved camera, mrcal's method (mrcal 2.2
// docs, "Projection uncertainty"), in C++:
//
// A pixel q is unprojected to a point p at a given distance (or to a
// direction, at infinity). The calibration's reference frame is only
// defined through the target poses, so p is carried into each view's
// target frame, p_i = T_i^-1 p, and a perturbed solution sees it at the
// MEAN of the perturbed T_i* p_i ("mean-frames"), projected through the
// perturbed intrinsics: q* = project(mean_i T_i* p_i; intrinsics*). With
// G = dq*/d(intrinsics, frames) at the optimum and the state covariance
// Var(b) of the solve (mrcal_solver.h),
//
//   Var(q) = G Var(b) G'.
//
// kIntrinsicsOnly drops the frame terms (the older, optimistic method).
// The valid-intrinsics region is mrcal's first criterion only: the cells
// whose worst-direction sigma is below a threshold (mrcal also checks the
// residuals' mean and spread per cell; not done here).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"
#include "libcal/intrinsics/intrinsics_problem.h"

namespace calbench {

enum class UncertaintyMethod { kMeanFrames, kIntrinsicsOnly };

struct UncertaintyOptions {
  double distance_mm = 0;  // <= 0: at infinity (directions only)
  UncertaintyMethod method = UncertaintyMethod::kMeanFrames;
};

// 2x2 covariance (px^2) of the projection of what pixel q sees. Throws
// IntrinsicsError if the solution carries no state covariance.
Eigen::Matrix2d ProjectionCovariance(const IntrinsicsSolution& solution, const Eigen::Vector2d& q,
                                     const UncertaintyOptions& options = {});

// sqrt of the larger eigenvalue: the 1-sigma error in the worst direction,
// the scalar mrcal plots.
double WorstDirectionSigma(const Eigen::Matrix2d& covariance);

// Pixel positions of a cols x rows grid spanning the imager (corners
// included), row by row.
std::vector<Eigen::Vector2d> ImagerGrid(ImagerSize imager, int cols, int rows);

struct UncertaintyMap {
  int cols = 0, rows = 0;
  std::vector<Eigen::Vector2d> pixels;  // ImagerGrid
  std::vector<double> sigma_px;         // worst-direction sigma per cell
  // sqrt(trace) of the covariance per cell: the RMS length of the
  // projection error, what a measured 2-D difference is compared with.
  std::vector<double> rms_px;
  double centre_sigma_px = 0;           // at the imager centre
  double threshold_px = 0;
  std::vector<std::uint8_t> valid;      // sigma_px < threshold
  // Outline of the largest valid region, pixels (mrcal's
  // valid_intrinsics_region polygon); empty if no cell is valid.
  std::vector<Eigen::Vector2d> valid_region_px;
};

// threshold_px <= 0 uses mrcal's default: 1 x the observation sigma.
UncertaintyMap ComputeUncertaintyMap(const IntrinsicsSolution& solution, int cols, int rows,
                                     double threshold_px = 0,
                                     const UncertaintyOptions& options = {});

// Projection difference of two models of one camera on a grid: each grid
// pixel is unprojected through a, at distance_mm (<= 0: 1e6 mm, i.e.
// effectively infinity), moved by T_b_a and projected through b. With
// fit_transform, T_b_a is the rigid transform that best aligns a's points
// to b's over the cells in mask (all cells if mask is empty) - mrcal
// show-projection-diff's "implied transformation" (fitted here on 3-D
// points, not by mrcal's reprojection cost) - else the identity.
struct ProjectionDiff {
  std::vector<Eigen::Vector2d> pixels;
  std::vector<double> diff_px;
  double rms_px = 0, max_px = 0;  // over the mask
  RigidTransform T_b_a;
};
ProjectionDiff CompareProjections(const LensModel& a, const LensModel& b, int cols, int rows,
                                  const std::vector<std::uint8_t>& mask, double distance_mm,
                                  bool fit_transform);

}  // namespace calbench
