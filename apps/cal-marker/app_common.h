// What cal-marker's commands share: the usage error, progress output, the
// report folder and the plot series of a curve that may jump.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/io/atomic_file.h"
#include "libcal/report/figures.h"
#include "libcal/report/html_report.h"
#include "rigs/display/render_display.h"

namespace calbench::markerapp {

// A usage error (exit 2): an output that cannot be written, a bad option.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CommonOptions {
  std::string report;  // report folder ("" none)
  bool force = false;
  std::string operator_name;
  std::vector<std::string> command_line;
};

// One line to stdout, flushed (progress reaches a pipe at once).
void Say(const std::string& text);

// Checks the report folder (UsageError naming --report) and acquires a
// display to draw on, before the work; nullopt without --report.
std::optional<rigs::RenderDisplay> PrepareReport(const CommonOptions& options);

// Writes the report folder, saying so; false (after printing why, and that
// `written` still holds) when it fails.
bool WriteReportFolder(const report::HtmlReport& page, const CommonOptions& options, const std::string& written);

void SayWritten(const std::vector<WriteResult>& written);

// A curve as plot lines, split where y is not finite, above y_cap, or
// jumps by more than `jump` between samples (so no line is drawn across a
// discontinuity); only the first line carries the name (one legend entry).
std::vector<report::Series> SplitSeries(const std::string& name, const std::vector<double>& x,
                                        const std::vector<double>& y, double jump, report::Rgb colour,
                                        double y_cap = 1e300, float width = 2);

}  // namespace calbench::markerapp
