// cal-wedge's report folder: a B-mode frame with its fitted face lines, the
// residuals per face, and a 3-D scene of the probe, the image plane and the
// phantom's faces (libcal/report).
#pragma once

#include <filesystem>

#include "apps/cal-wedge/calibrate.h"
#include "libcal/report/html_report.h"

namespace calbench::wedge {

// Needs a display (rigs/display/render_display.h) for the VTK figures.
report::ReportWritten WriteWedgeReport(const std::filesystem::path& dir, const Phantom& phantom, const Run& run,
                                       const std::vector<FrameSegmentation>& segmentations,
                                       const Calibration& calibration, bool force);

}  // namespace calbench::wedge
