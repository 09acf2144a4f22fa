#include "apps/track-marker/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>

#include "apps/common/app.h"
#include "libcal/report/figures.h"

namespace calbench::trackmarker {
namespace {

using app::Num;

// Fig. 17b: the slice (grey levels), the axis (v = 0) and the ridges found
// (diamonds on the surface contour at l_i).
report::HeatMapSpec SliceFigure(const TrackedVolume& v) {
  const RidgeDetection& d = *v.detection;
  const RidgeSlice& s = d.slice;
  report::HeatMapSpec spec;
  spec.title = v.source + ": the slice through the shaft axis and the probe's apex, with the ridges found";
  spec.x.label = "along the shaft from frame A's origin, s (mm)";
  spec.y.label = "from the axis towards the probe, v (mm)";
  spec.value_label = "grey level";
  spec.value_min = 0;
  spec.value_max = 255;
  spec.grid.cols = s.columns;
  spec.grid.rows = s.rows;
  spec.grid.x_min = s.s0 - 0.5 * s.pixel_mm;
  spec.grid.x_max = s.s0 + (s.columns - 0.5) * s.pixel_mm;
  spec.grid.y_min = s.v0 - 0.5 * s.pixel_mm;
  spec.grid.y_max = s.v0 + (s.rows - 0.5) * s.pixel_mm;
  spec.grid.values.assign(s.pixels.begin(), s.pixels.end());
  spec.overlays.push_back({"shaft axis", {{s.ColumnS(0), 0}, {s.ColumnS(s.columns - 1), 0}}, false,
                           report::Rgb{255, 60, 60}, 2.5f});
  report::Polyline contour{"surface contour", {}, false, report::Rgb{80, 200, 255}, 1.5f};
  for (int c = 0; c < s.columns && c < int(s.contour.size()); ++c)
    if (std::isfinite(s.contour[std::size_t(c)])) contour.points.emplace_back(s.ColumnS(c), s.contour[std::size_t(c)]);
  if (contour.points.size() >= 2) spec.overlays.push_back(contour);
  const double r = std::max(0.25, 2 * s.pixel_mm);
  for (int i = 0; i < d.l.size(); ++i) {
    const int c = std::clamp(int(std::lround((d.l(i) - s.s0) / s.pixel_mm)), 0, std::max(0, s.columns - 1));
    const double cv = c < int(s.contour.size()) ? s.contour[std::size_t(c)] : NAN;
    const double v_mm = std::isfinite(cv) ? cv : s.surface_v;
    spec.overlays.push_back({i == 0 ? "ridges found" : "",
                             {{d.l(i) - r, v_mm}, {d.l(i), v_mm + r}, {d.l(i) + r, v_mm}, {d.l(i), v_mm - r}},
                             true,
                             report::Rgb{255, 220, 0},
                             2.5f});
  }
  spec.size = {1000, 420};
  return spec;
}

// One quantity over time: measured, filtered and the truth.
report::PlotSpec OverTime(const std::string& title, const std::string& label, const std::vector<TrackedVolume>& volumes,
                          const std::vector<std::optional<VolumeTruthRow>>& truth, bool theta) {
  report::PlotSpec plot;
  plot.title = title;
  plot.x.label = "time (s)";
  plot.y.label = label;
  report::Series measured{"measured", {}, {}, {}, report::Mark::kPoints, report::Rgb{90, 90, 230}, 5};
  report::Series filtered{"filtered (Kalman)", {}, {}, {}, report::Mark::kPoints, report::Rgb{230, 120, 0}, 4};
  report::Series truths{"truth", {}, {}, {}, report::Mark::kPoints, report::Rgb{40, 160, 40}, 3};
  report::Series jumps{"jump (filter re-initialised)", {}, {}, {}, report::Mark::kPoints, report::Rgb{220, 0, 0}, 9};
  for (std::size_t k = 0; k < volumes.size(); ++k) {
    const TrackedVolume& v = volumes[k];
    if (v.measured) {
      measured.x.push_back(v.time_s);
      measured.y.push_back(theta ? v.measured->solve.theta : v.measured->solve.t);
    }
    if (v.pose) {
      filtered.x.push_back(v.time_s);
      filtered.y.push_back(theta ? v.theta : v.t);
    }
    if (v.status == TrackStatus::kJump) {
      jumps.x.push_back(v.time_s);
      jumps.y.push_back(theta ? v.theta : v.t);
    }
    if (k < truth.size() && truth[k] && truth[k]->marker_in_view) {
      truths.x.push_back(v.time_s);
      truths.y.push_back(theta ? truth[k]->theta : truth[k]->t);
    }
  }
  for (report::Series* s : {&truths, &measured, &filtered, &jumps})
    if (!s->x.empty()) plot.series.push_back(*s);
  if (theta) plot.y.min = 0, plot.y.max = 2 * std::numbers::pi;
  return plot;
}

report::PlotSpec PositionOverTime(const std::vector<TrackedVolume>& volumes,
                                  const std::vector<std::optional<VolumeTruthRow>>& truth) {
  report::PlotSpec plot;
  plot.title = "marker position in the image frame over time (as the paper's Fig. 20)";
  plot.x.label = "time (s)";
  plot.y.label = "position (mm)";
  const char* names[3] = {"x", "y", "z"};
  const report::Rgb colours[3] = {{200, 40, 40}, {40, 150, 40}, {40, 40, 200}};
  for (int i = 0; i < 3; ++i) {
    report::Series filtered{std::string(names[i]) + " filtered", {}, {}, {}, report::Mark::kLineAndPoints, colours[i], 2};
    report::Series truths{std::string(names[i]) + " truth", {}, {}, {}, report::Mark::kPoints, colours[i], 6};
    for (std::size_t k = 0; k < volumes.size(); ++k) {
      if (volumes[k].T_im_M) {
        filtered.x.push_back(volumes[k].time_s);
        filtered.y.push_back(volumes[k].T_im_M->translation()(i));
      }
      if (k < truth.size() && truth[k] && truth[k]->marker_in_view) {
        truths.x.push_back(volumes[k].time_s);
        truths.y.push_back(truth[k]->T_im_M.translation()(i));
      }
    }
    if (!filtered.x.empty()) plot.series.push_back(filtered);
    if (!truths.x.empty()) plot.series.push_back(truths);
  }
  return plot;
}

}  // namespace

TruthErrors CompareWithTruth(const std::vector<TrackedVolume>& volumes,
                             const std::vector<std::optional<VolumeTruthRow>>& truth) {
  TruthErrors e;
  double p2 = 0, th2 = 0, ax2 = 0;
  for (std::size_t k = 0; k < volumes.size() && k < truth.size(); ++k) {
    if (!volumes[k].T_im_M || !truth[k] || !truth[k]->marker_in_view) continue;
    const RigidTransform& T = *volumes[k].T_im_M;
    const double dp = (T.translation() - truth[k]->T_im_M.translation()).norm();
    const Eigen::Vector3d z = T.rotation().col(2), zt = truth[k]->T_im_M.rotation().col(2);
    const double axis = std::acos(std::clamp(z.dot(zt), -1.0, 1.0));
    const double dtheta = AngleDifference(volumes[k].theta, truth[k]->theta);
    ++e.count;
    p2 += dp * dp;
    th2 += dtheta * dtheta;
    ax2 += axis * axis;
    e.position_max_mm = std::max(e.position_max_mm, dp);
  }
  if (e.count > 0) {
    e.position_rms_mm = std::sqrt(p2 / e.count);
    e.theta_rms_rad = std::sqrt(th2 / e.count);
    e.axis_rms_rad = std::sqrt(ax2 / e.count);
  }
  return e;
}

report::HtmlReport TrackReport(const std::string& title, const std::vector<TrackedVolume>& volumes,
                               const std::vector<std::optional<VolumeTruthRow>>& truth, const TrackedVolume* shown) {
  report::HtmlReport page(title);
  page.AddSection("Per-volume outcomes");
  std::map<std::string, int> counts;
  for (const TrackedVolume& v : volumes) ++counts[std::string(ToString(v.status)) + " / filter " + ToString(v.filter)];
  report::Table table{"Volumes by outcome (status / filter step)", {"outcome", "volumes"}, {}};
  for (const auto& [name, n] : counts) table.rows.push_back({name, std::to_string(n)});
  page.AddTable(table);
  report::Table problems{"Volumes without a pose, and jumps", {"volume", "status", "filter", "why"}, {}};
  for (const TrackedVolume& v : volumes)
    if (v.status != TrackStatus::kOk)
      problems.rows.push_back({std::to_string(v.index), ToString(v.status), ToString(v.filter), v.detail});
  if (!problems.rows.empty()) page.AddTable(problems);
  const TruthErrors e = CompareWithTruth(volumes, truth);
  if (e.count > 0)
    page.AddParagraph("Against the simulation's truth over " + std::to_string(e.count) +
                      " volumes with a pose: position RMS " + Num(e.position_rms_mm) + " mm (max " +
                      Num(e.position_max_mm) + " mm; the paper's water tank: 0.7 mm mean), roll theta RMS " +
                      Num(e.theta_rms_rad, 4) + " rad, shaft axis RMS " + Num(e.axis_rms_rad, 4) + " rad.");
  if (shown && shown->detection && shown->detection->slice.columns > 1 && shown->detection->slice.rows > 1) {
    page.AddSection("The marker in the slice through the shaft (Fig. 17b)");
    const report::HeatMapSpec slice = SliceFigure(*shown);
    page.AddFigure("slice.png",
                   shown->source + ": the slice in the plane of the shaft axis and the apex; red line: the "
                                   "estimated shaft axis, yellow diamonds: the ridges found",
                   [slice](const std::filesystem::path& png) { report::WriteHeatMapPng(png, slice); });
  }
  page.AddSection("Roll theta and shift t over time");
  const report::PlotSpec theta = OverTime("marker roll theta over time", "theta (rad)", volumes, truth, true);
  page.AddFigure("theta.png", "theta: measured per volume, filtered, and the truth where known",
                 [theta](const std::filesystem::path& png) { report::WritePlotPng(png, theta); });
  const report::PlotSpec t = OverTime("marker shift t along the shaft over time", "t (mm)", volumes, truth, false);
  page.AddFigure("t.png", "t (from frame A's origin, where the axis enters the volume): measured, filtered, truth",
                 [t](const std::filesystem::path& png) { report::WritePlotPng(png, t); });
  const report::PlotSpec position = PositionOverTime(volumes, truth);
  page.AddFigure("position.png", "the marker origin in the image frame: filtered, and the truth where known",
                 [position](const std::filesystem::path& png) { report::WritePlotPng(png, position); });
  return page;
}

}  // namespace calbench::trackmarker
