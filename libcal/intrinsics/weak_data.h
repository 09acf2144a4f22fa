// Warnings about data that gives a calibration but not a trustworthy one:
// the solve succeeds, the numbers look plausible, and only these checks
// say that they are not to be relied on. The app prints them and records
// them in the document (results.warnings).
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "libcal/intrinsics/cross_check.h"
#include "libcal/intrinsics/intrinsics_problem.h"

namespace calbench {

struct DataWarning {
  std::string code;     // stable identifier, e.g. "few_views"
  std::string message;  // what is weak and what to do
};

// Views a model needs for a trustworthy solve:
//
//   max(kMinViewsAnyModel, ceil(5 N / (2 c - 30)))
//
// with N the model's intrinsics count and c the mean valid corners per
// view. Each view brings 2c measurements and 6 pose unknowns; asking for
// 5 measurements per unknown, 2cV >= 5 (N + 6V), gives the second term
// (mrcal's own splined example, 30x18 knots from ~40 views of 10x10
// corners, has ~6). The floor of 10 is Zhang's and OpenCV's practice for
// the simplest models, and mrcal's uncertainty also needs the views to
// cover the imager. With c <= 15 no number of views reaches the ratio:
// returns INT_MAX.
inline constexpr int kMinViewsAnyModel = 10;
int MinViewsForModel(int num_intrinsics, double corners_per_view);

// "few_views" if the solve used fewer views than MinViewsForModel.
std::optional<DataWarning> FewViewsWarning(const IntrinsicsSolution& solution);

// "small_valid_region" if the valid-intrinsics region covers less than
// min_fraction of the imager.
inline constexpr double kDefaultMinValidRegion = 0.5;
std::optional<DataWarning> SmallValidRegionWarning(double fraction, double min_fraction,
                                                   double threshold_px);

// "cross_check_disagrees" if the halves differ beyond their own
// uncertainty (HalvesCrossCheck::agree), "cross_check_empty" if no cell was
// well determined in both halves.
std::optional<DataWarning> CrossCheckWarning(const HalvesCrossCheck& check);

// "larger_board" if the images show a board larger than the one declared
// (found = the larger inner-corner count cols x rows that was detected):
// every view then matches a sub-board at an arbitrary offset, and the
// board's origin differs between views.
std::optional<DataWarning> LargerBoardWarning(int declared_cols, int declared_rows,
                                              const std::optional<std::pair<int, int>>& found);

}  // namespace calbench
