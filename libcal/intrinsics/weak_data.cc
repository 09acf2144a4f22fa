#include "libcal/intrinsics/weak_data.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>

namespace calbench {
namespace {

std::string Fixed(double x, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, x);
  return buffer;
}

std::string Percent(double fraction) { return Fixed(100 * fraction, 0) + "%"; }

}  // namespace

int MinViewsForModel(int num_intrinsics, double corners_per_view) {
  const double spare = 2 * corners_per_view - 30;  // 2c - 5 x 6 per view
  if (spare <= 0) return INT_MAX;
  return std::max(kMinViewsAnyModel, int(std::ceil(5.0 * num_intrinsics / spare)));
}

std::optional<DataWarning> FewViewsWarning(const IntrinsicsSolution& s) {
  const int views = int(s.used_views.size());
  if (views == 0) return std::nullopt;
  const int n = int(s.model.intrinsics().size());
  const double c = double(s.num_corners) / views;
  const int need = MinViewsForModel(n, c);
  if (views >= need) return std::nullopt;
  const std::string need_text = need == INT_MAX ? "more corners per view (over 15)"
                                                : "at least " + std::to_string(need) + " views";
  return DataWarning{
      "few_views",
      std::to_string(views) + " views of ~" + Fixed(c, 0) + " corners for " + s.model.name() +
          " (" + std::to_string(n) + " intrinsics): a trustworthy solve needs " + need_text +
          " (5 corner measurements per unknown, and no fewer than " +
          std::to_string(kMinViewsAnyModel) +
          " views); add views that tilt the board and fill the imager's corners, or use a "
          "leaner model"};
}

std::optional<DataWarning> SmallValidRegionWarning(double fraction, double min_fraction,
                                                   double threshold_px) {
  if (fraction >= min_fraction) return std::nullopt;
  return DataWarning{
      "small_valid_region",
      "the valid-intrinsics region (projection sigma < " + Fixed(threshold_px, 3) +
          " px) covers " + Percent(fraction) + " of the imager, under " + Percent(min_fraction) +
          ": outside it the model is not known to that accuracy; add views whose board reaches "
          "the uncovered parts"};
}

std::optional<DataWarning> CrossCheckWarning(const HalvesCrossCheck& c) {
  if (c.compared_cells == 0) {
    return DataWarning{"cross_check_empty",
                       "cross-check: no part of the imager is well determined by both halves of "
                       "the views; there is nothing to compare (add views)"};
  }
  if (c.agree) return std::nullopt;
  return DataWarning{
      "cross_check_disagrees",
      "cross-check: the even and odd halves differ by " + Fixed(c.diff.rms_px, 3) + " px RMS, " +
          Fixed(c.diff.rms_px / c.expected_rms_px, 1) + "x the " + Fixed(c.expected_rms_px, 3) +
          " px their own uncertainty predicts (limit " + Fixed(kCrossCheckAgreementFactor, 0) +
          "x): the reported uncertainty is too small - the lens model is too lean for this "
          "lens, or views or corners are bad"};
}

std::optional<DataWarning> LargerBoardWarning(int declared_cols, int declared_rows,
                                              const std::optional<std::pair<int, int>>& found) {
  if (!found) return std::nullopt;
  return DataWarning{
      "larger_board",
      "the images show a " + std::to_string(found->first) + "x" + std::to_string(found->second) +
          " board, larger than the declared " + std::to_string(declared_cols) + "x" +
          std::to_string(declared_rows) +
          " (inner corners): each view then matched part of it at an arbitrary offset; declare "
          "the board as it is"};
}

}  // namespace calbench
