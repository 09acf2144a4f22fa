#include "libcal/intrinsics/cross_check.h"

#include "libcal/intrinsics/mrcal_solver.h"

#include <algorithm>
#include <cmath>

namespace calbench {
namespace {

IntrinsicsProblem Half(const IntrinsicsProblem& problem, const std::vector<int>& used, int parity) {
  IntrinsicsProblem half{problem.target, problem.imager, {}};
  for (std::size_t k = 0; k < used.size(); ++k) {
    if (int(k % 2) == parity) half.views.push_back(problem.views[std::size_t(used[k])]);
  }
  return half;
}

}  // namespace

HalvesCrossCheck CrossCheckHalves(const IntrinsicsProblem& problem,
                                  const IntrinsicsOptions& options, int cols, int rows,
                                  double distance_mm) {
  const std::vector<int> used = UsableViews(problem, options);
  HalvesCrossCheck out;
  out.even = SolveIntrinsicsMrcal(Half(problem, used, 0), options);
  out.odd = SolveIntrinsicsMrcal(Half(problem, used, 1), options);
  const UncertaintyOptions u{distance_mm, UncertaintyMethod::kMeanFrames};
  const UncertaintyMap me = ComputeUncertaintyMap(out.even, cols, rows, 0, u);
  const UncertaintyMap mo = ComputeUncertaintyMap(out.odd, cols, rows, 0, u);
  // Compare where both halves are well determined: below twice each half's
  // centre uncertainty or its observation sigma, whichever is larger (a
  // half has ~1.4x the full set's uncertainty, so mrcal's 1-sigma region
  // is often nearly empty for it).
  const double te = std::max(out.even.sigma_px, 2 * me.centre_sigma_px);
  const double to = std::max(out.odd.sigma_px, 2 * mo.centre_sigma_px);
  std::vector<std::uint8_t> mask(me.valid.size());
  for (std::size_t i = 0; i < mask.size(); ++i) mask[i] = me.sigma_px[i] < te && mo.sigma_px[i] < to;
  out.diff = CompareProjections(out.even.model, out.odd.model, cols, rows, mask, distance_mm, true);
  double sum = 0;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i]) continue;
    sum += me.rms_px[i] * me.rms_px[i] + mo.rms_px[i] * mo.rms_px[i];
    ++out.compared_cells;
  }
  if (out.compared_cells > 0) out.expected_rms_px = std::sqrt(sum / out.compared_cells);
  out.agree = out.compared_cells > 0 &&
              out.diff.rms_px <= kCrossCheckAgreementFactor * out.expected_rms_px;
  return out;
}

}  // namespace calbench
