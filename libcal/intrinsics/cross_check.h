// The empirical cross-check of the uncertainty: calibrate twice from
// disjoint halves of the views (even / odd) and compare the two models'
// projections on a grid, with the implied rigid transform fitted out
// (CompareProjections). If the reported uncertainty is right, the
// difference is about sqrt(2) x the per-half uncertainty.
#pragma once

#include "libcal/intrinsics/intrinsics_problem.h"
#include "libcal/intrinsics/uncertainty.h"

namespace calbench {

struct HalvesCrossCheck {
  IntrinsicsSolution even, odd;
  // Over the cells where both halves' worst-direction sigma is below
  // max(their observation sigma, 2 x their centre sigma).
  ProjectionDiff diff;
  // The difference the halves' own uncertainty predicts over the same
  // cells: sqrt(mean(rms_even^2 + rms_odd^2)) (independent halves add
  // their covariances; rms = UncertaintyMap::rms_px). 0 if no cell.
  double expected_rms_px = 0;
  int compared_cells = 0;
  // diff.rms_px <= kCrossCheckAgreementFactor x expected_rms_px. Fitting
  // the implied transform only lowers the difference, so agreeing halves
  // stay below expected_rms_px; the cells are strongly correlated, so the
  // field behaves like a few 2-D Gaussian modes, and one such mode exceeds
  // twice its RMS with probability exp(-4) ~ 2%.
  bool agree = false;
};
inline constexpr double kCrossCheckAgreementFactor = 2.0;

// Throws IntrinsicsError if a half has fewer than options.min_views views.
HalvesCrossCheck CrossCheckHalves(const IntrinsicsProblem& problem,
                                  const IntrinsicsOptions& options, int cols, int rows,
                                  double distance_mm);

}  // namespace calbench
