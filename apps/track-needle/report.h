// track-needle's report pages and the sensitivity study's CSV.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "rigs/tracking/needle_tracking.h"
#include "libcal/camera/image.h"
#include "libcal/needle/sensitivity.h"
#include "libcal/report/html_report.h"

namespace calbench::track_needle {

struct ReportFrame {
  FrameResult result;
  ImageU8 image;  // empty for frames given as points
};

// A tracking page: per frame (at most the first few with a needle) the
// image with the extracted edge points and the fitted centreline, and the
// needle in the ultrasound image plane (when an image-to-transducer
// calibration is loaded); a table of every frame.
report::HtmlReport TrackingReport(const std::vector<ReportFrame>& frames, const TrackerCalibration& calibration,
                                  int max_figures = 3);

// The sensitivity study: CSV rows "scenario,value,rms_error_mm,..." ...
std::string SensitivityCsv(const std::vector<SensitivityRow>& rows);
// ... and its page: one plot per curve of Fig. 12 (a)-(e).
report::HtmlReport SensitivityReport(const std::vector<SensitivityRow>& rows, const SensitivityOptions& options);

}  // namespace calbench::track_needle
