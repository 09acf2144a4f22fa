// track-marker's output: one row per volume with T_im_M and its flags, as
// JSON lines (.jsonl, .json) or CSV (.csv).
//
// JSON lines: one object per volume,
//   {"index", "source", "time_s", "status" (ok, jump, wrong_size, ...),
//    "filter" (initialised, accepted, reinitialised, coasted, lost),
//    "lost", "tentative" (a track not yet confirmed: its first volumes,
//    and those right after a jump), "detail", "mahalanobis2" (null without prediction),
//    "T_im_M": 4 x 4 rows (null unless ok / jump), "position_mm", "phi_rad",
//    "psi_rad", "theta_rad", "t_mm" (the filtered pose; null likewise),
//    "measured": {"theta_rad", "t_mm", "l_mm", "residual_mm", "ambiguous",
//                 "T_im_M"} (null without a measurement),
//    "truth": {"T_im_M", "theta_rad", "t_mm", "marker_in_view"} (simulated
//             sequences only)}.
// CSV: the same per volume, flat (T_im_M as r00 .. r22, tx, ty, tz), empty
// cells where JSON has null.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "libcal/marker/marker_tracker.h"

namespace calbench::trackmarker {

// The truth of a simulated volume.
struct VolumeTruthRow {
  RigidTransform T_im_M;
  double theta = 0;
  double t = 0;
  bool marker_in_view = false;
};

enum class OutputFormat { kJsonLines, kCsv };
// From the file name: .csv is CSV, .jsonl / .json / anything else JSON lines.
OutputFormat FormatOf(const std::string& path);

// truth: empty, or one entry per volume (nullopt where unknown).
std::string FormatTrack(const std::vector<TrackedVolume>& volumes,
                        const std::vector<std::optional<VolumeTruthRow>>& truth, OutputFormat format);

}  // namespace calbench::trackmarker
