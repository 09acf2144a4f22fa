// What cal-marker's commands share: apps/common's usage error, progress
// output and numbers (under the names the commands use), the report folder
// of --report and the plot series of a curve that may jump.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "apps/common/app.h"
#include "libcal/io/atomic_file.h"
#include "libcal/report/figures.h"
#include "libcal/report/html_report.h"
#include "rigs/display/render_display.h"

namespace calbench::markerapp {

using app::Num;
using app::Say;
using app::UsageError;

struct CommonOptions {
  std::string report;  // report folder ("" none)
  bool force = false;
  std::string operator_name;
  std::vector<std::string> command_line;
};

// app::PrepareReportFolder of --report, before the work.
std::optional<rigs::RenderDisplay> PrepareReport(const CommonOptions& options);

// app::WriteReport of the page into --report, saying each figure drawn;
// false (after printing why, and that `written` still holds) when it fails.
bool WriteReportFolder(const report::HtmlReport& page, const CommonOptions& options, const std::string& written);

void SayWritten(const std::vector<WriteResult>& written);

// A curve as plot lines, split where y is not finite, above y_cap, or
// jumps by more than `jump` between samples (so no line is drawn across a
// discontinuity); only the first line carries the name (one legend entry).
std::vector<report::Series> SplitSeries(const std::string& name, const std::vector<double>& x,
                                        const std::vector<double>& y, double jump, report::Rgb colour,
                                        double y_cap = 1e300, float width = 2);

}  // namespace calbench::markerapp
