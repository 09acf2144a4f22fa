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
};

// Throws IntrinsicsError if a half has fewer than options.min_views views.
HalvesCrossCheck CrossCheckHalves(const IntrinsicsProblem& problem,
                                  const IntrinsicsOptions& options, int cols, int rows,
                                  double distance_mm);

}  // namespace calbench
