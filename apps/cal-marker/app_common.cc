#include "apps/cal-marker/app_common.h"

#include <cmath>

namespace calbench::markerapp {

std::optional<rigs::RenderDisplay> PrepareReport(const CommonOptions& c) {
  return app::PrepareReportFolder(c.report, c.force);
}

bool WriteReportFolder(const report::HtmlReport& page, const CommonOptions& c, const std::string& written) {
  const auto write = [&] {
    return page.Write(c.report, {.force = c.force}, [](const std::string& file, int index, int count) {
      Say("  drawing " + file + " (" + std::to_string(index + 1) + "/" + std::to_string(count) + ")");
    });
  };
  return app::WriteReport("cal-marker", write, written);
}

void SayWritten(const std::vector<WriteResult>& written) {
  for (const WriteResult& w : written) {
    Say("wrote " + w.path.string());
    if (w.backup) Say("(the previous file is kept as " + w.backup->string() + ")");
  }
}

std::vector<report::Series> SplitSeries(const std::string& name, const std::vector<double>& x,
                                        const std::vector<double>& y, double jump, report::Rgb colour, double y_cap,
                                        float width) {
  std::vector<report::Series> out;
  report::Series current{name, {}, {}, {}, report::Mark::kLine, colour, width};
  auto flush = [&] {
    if (current.x.size() > 1) {
      out.push_back(current);
      current.name.clear();
    }
    current.x.clear();
    current.y.clear();
  };
  for (std::size_t k = 0; k < x.size(); ++k) {
    const bool usable = std::isfinite(y[k]) && y[k] <= y_cap;
    if (!usable || (!current.y.empty() && std::abs(y[k] - current.y.back()) > jump)) flush();
    if (usable) current.x.push_back(x[k]), current.y.push_back(y[k]);
  }
  flush();
  return out;
}

}  // namespace calbench::markerapp
