// track-marker's report page: the slice through the shaft with the detected
// ridges and the axis (the marker paper's Fig. 17b), theta and t over time
// (measured, filtered, and the truth of a simulated sequence), the position
// over time, and the per-volume outcomes.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "apps/track-marker/output.h"
#include "libcal/marker/marker_tracker.h"
#include "libcal/report/html_report.h"

namespace calbench::trackmarker {

// The errors of the filtered poses against the truth (simulated sequences):
// over the volumes with a pose and the marker in view.
struct TruthErrors {
  int count = 0;
  double position_rms_mm = 0, position_max_mm = 0;
  double theta_rms_rad = 0, axis_rms_rad = 0;
};
TruthErrors CompareWithTruth(const std::vector<TrackedVolume>& volumes,
                             const std::vector<std::optional<VolumeTruthRow>>& truth);

// shown: a volume tracked with keep_images (its slice is drawn); may be null.
report::HtmlReport TrackReport(const std::string& title, const std::vector<TrackedVolume>& volumes,
                               const std::vector<std::optional<VolumeTruthRow>>& truth, const TrackedVolume* shown);

}  // namespace calbench::trackmarker
