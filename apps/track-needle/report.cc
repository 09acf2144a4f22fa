#include "apps/track-needle/report.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "libcal/report/figures.h"

namespace calbench::track_needle {

namespace {

std::string Fixed(double v, int digits = 2) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

// The frame as a grey heat map, every `step`-th pixel (a 1288 x 964 frame
// at step 4 is 322 x 241 cells: legible, quick to draw).
report::Grid ImageGrid(const ImageU8& image, int step) {
  report::Grid g;
  g.cols = image.width / step;
  g.rows = image.height / step;
  g.x_min = -0.5;
  g.x_max = g.cols * step - 0.5;
  g.y_min = -0.5;
  g.y_max = g.rows * step - 0.5;
  g.values.resize(std::size_t(g.cols) * std::size_t(g.rows));
  for (int r = 0; r < g.rows; ++r)
    for (int c = 0; c < g.cols; ++c) g.at(c, r) = image.at(c * step + step / 2, r * step + step / 2);
  return g;
}

report::Polyline Marker(const Eigen::Vector2d& at, double size) {
  report::Polyline p;
  p.points = {at + Eigen::Vector2d(-size, 0), at + Eigen::Vector2d(0, -size), at + Eigen::Vector2d(size, 0),
              at + Eigen::Vector2d(0, size)};
  p.closed = true;
  p.color = report::Rgb{230, 40, 40};
  p.width = 2.5f;
  return p;
}

void DrawFrame(const std::filesystem::path& png, const ReportFrame& f) {
  report::HeatMapSpec spec;
  spec.title = f.result.frame + ": extracted edge points (red) and fitted centreline (yellow)";
  spec.x = {"u (px)", -0.5, f.image.width - 0.5, false};
  spec.y = {"v (px)", -0.5, f.image.height - 0.5, true};
  spec.grid = ImageGrid(f.image, 4);
  spec.value_label = "grey level";
  spec.value_min = 0;
  spec.value_max = 255;
  if (f.result.centreline) {
    const ImageLine2& l = *f.result.centreline;
    const double reach = std::hypot(f.image.width, f.image.height);
    report::Polyline line{"centreline", {l.point - reach * l.direction, l.point + reach * l.direction}, false,
                          report::Rgb{250, 220, 30}, 1.5f};
    // Clip to the image: VTK would otherwise widen the axes.
    for (Eigen::Vector2d& p : line.points) {
      const Eigen::Vector2d d = l.direction;
      double t_lo = -1e18, t_hi = 1e18;
      for (int a = 0; a < 2; ++a) {
        const double lo = -0.5, hi = (a == 0 ? f.image.width : f.image.height) - 0.5;
        if (std::abs(d[a]) < 1e-12) continue;
        const double t0 = (lo - l.point[a]) / d[a], t1 = (hi - l.point[a]) / d[a];
        t_lo = std::max(t_lo, std::min(t0, t1));
        t_hi = std::min(t_hi, std::max(t0, t1));
      }
      p = l.point + (&p == &line.points.front() ? t_lo : t_hi) * d;
    }
    spec.overlays.push_back(line);
  }
  for (size_t i = 0; i < f.result.edge_points_px.size(); ++i) {
    report::Polyline m = Marker(f.result.edge_points_px[i], 8);
    m.name = i == 0 ? "edge points Q_i" : "";
    spec.overlays.push_back(m);
  }
  spec.size = {1000, 780};
  report::WriteHeatMapPng(png, spec);
}

// The needle in the ultrasound image plane: its line projected onto the
// plane (x lateral, y depth) over +-30 mm of elevation, and the
// intersection point.
void DrawUltrasoundPlane(const std::filesystem::path& png, const FrameResult& r) {
  report::PlotSpec spec;
  spec.title = r.frame + ": the needle in the ultrasound image plane (projection of |z| <= 30 mm, intersection)";
  spec.x = {"lateral x (mm)", std::nullopt, std::nullopt, false};
  spec.y = {"depth y (mm)", std::nullopt, std::nullopt, true};
  report::Series trace{"needle projected on the image plane", {}, {}, {}, report::Mark::kLine, report::Rgb{40, 90, 200}, 2};
  const NeedleLine& l = *r.image;
  const double tz = std::abs(l.direction.z()) > 1e-9 ? 30 / std::abs(l.direction.z()) : 60;
  for (int k = -20; k <= 20; ++k) {
    const Eigen::Vector3d p = (r.intersection_mm ? *r.intersection_mm : l.point) + (k / 20.0) * tz * l.direction;
    trace.x.push_back(p.x());
    trace.y.push_back(p.y());
  }
  spec.series.push_back(trace);
  if (r.intersection_mm) {
    spec.series.push_back({"intersection (" + Fixed(r.intersection_mm->x()) + ", " + Fixed(r.intersection_mm->y()) +
                               ") mm",
                           {r.intersection_mm->x()}, {r.intersection_mm->y()}, {}, report::Mark::kPoints,
                           report::Rgb{220, 40, 40}, 10});
  }
  report::WritePlotPng(png, spec);
}

std::vector<const SensitivityRow*> RowsOf(const std::vector<SensitivityRow>& rows, const std::string& scenario) {
  std::vector<const SensitivityRow*> out;
  for (const SensitivityRow& r : rows)
    if (r.scenario == scenario) out.push_back(&r);
  return out;
}

report::Series SeriesOf(const std::vector<SensitivityRow>& rows, const std::string& scenario, const std::string& name) {
  report::Series s;
  s.name = name;
  for (const SensitivityRow* r : RowsOf(rows, scenario)) {
    s.x.push_back(r->value);
    s.y.push_back(r->rms_error_mm);
  }
  return s;
}

}  // namespace

report::HtmlReport TrackingReport(const std::vector<ReportFrame>& frames, const TrackerCalibration& calibration,
                                  int max_figures) {
  report::HtmlReport page("track-needle");
  page.AddParagraph("Camera: " + calibration.lens.name() + " " + std::to_string(calibration.lens.imager().width) +
                    "x" + std::to_string(calibration.lens.imager().height) + " (" + calibration.camera_source +
                    "); calibration read through " + CalibrationLibrary() + ".");
  report::Table t;
  t.caption = "Every frame: the needle line in the camera frame and its intersection with the ultrasound image";
  t.header = {"frame", "edges", "P_1 camera (mm)", "direction", "intersection (mm)", "reprojection (px)", "note"};
  for (const ReportFrame& f : frames) {
    const FrameResult& r = f.result;
    if (!r.found) {
      t.rows.push_back({r.frame, std::to_string(r.edge_points_px.size()), "", "", "", "", r.reason});
      continue;
    }
    auto v3 = [](const Eigen::Vector3d& v, int d) { return Fixed(v.x(), d) + " " + Fixed(v.y(), d) + " " + Fixed(v.z(), d); };
    t.rows.push_back({r.frame, std::to_string(r.edge_points_px.size()), v3(r.camera.point, 2),
                      v3(r.camera.direction, 4),
                      r.intersection_mm ? Fixed(r.intersection_mm->x()) + " " + Fixed(r.intersection_mm->y()) : "",
                      Fixed(r.pose.reprojection_rms_px, 3), r.pose.refined ? "refined" : "closed form"});
  }
  page.AddTable(t);
  int drawn = 0;
  for (const ReportFrame& f : frames) {
    if (drawn >= max_figures || !f.result.found) continue;
    const std::string id = "frame" + std::to_string(drawn++);
    page.AddSection(f.result.frame);
    if (!f.image.empty()) {
      page.AddFigure(id + "-edges.png", "The frame with the extracted marking edge points and the fitted centreline.",
                     [f](const std::filesystem::path& png) { DrawFrame(png, f); });
    }
    if (f.result.image) {
      const FrameResult r = f.result;
      page.AddFigure(id + "-ultrasound.png", "The needle in the ultrasound image plane.",
                     [r](const std::filesystem::path& png) { DrawUltrasoundPlane(png, r); });
    }
  }
  return page;
}

std::string SensitivityCsv(const std::vector<SensitivityRow>& rows) {
  std::ostringstream s;
  s << "scenario,value,rms_error_mm,mean_error_mm,trials,failures\n" << std::setprecision(10);
  for (const SensitivityRow& r : rows) {
    s << r.scenario << "," << r.value << "," << r.rms_error_mm << "," << r.mean_error_mm << "," << r.trials << ","
      << r.failures << "\n";
  }
  return s.str();
}

report::HtmlReport SensitivityReport(const std::vector<SensitivityRow>& rows, const SensitivityOptions& o) {
  report::HtmlReport page("Needle pose sensitivity (Najafi et al. 2015, Fig. 12)");
  page.AddParagraph("Monte Carlo over the closed-form pose: edge noise sigma " + Fixed(o.edge_sigma_px, 1) + " px, " +
                    std::to_string(o.trials) + " trials per value, seed " + std::to_string(o.seed) +
                    ". Base case: target depth " + Fixed(o.base.depth_mm, 0) + " mm, tilt " +
                    Fixed(o.base.tilt_deg, 0) + " deg, yaw " + Fixed(o.base.yaw_deg, 0) + " deg, " +
                    std::to_string(o.base.num_points) + " edge points; camera " +
                    (o.camera ? Fixed(o.camera->height_mm, 0) + " mm above the skin and " +
                                    Fixed(o.camera->elevation_mm, 0) + " mm out of the image plane"
                              : std::string("placed to see the tilt curve")) +
                    ", optical axis " +
                    Fixed(o.geometry.camera_to_plane_deg, 0) +
                    " deg to the image plane. Error: distance of the estimated from the true intersection of the "
                    "needle with the ultrasound image plane (RMS).");
  struct Curve {
    std::string file, title, x_label;
    std::vector<std::pair<std::string, std::string>> series;  // scenario, legend
  };
  const std::vector<Curve> curves = {
      {"depth.png", "(a) error vs target depth", "target depth (mm)", {{"depth", "edge noise"}}},
      {"tilt.png", "(b) error vs tilt (needle to image plane)", "tilt (deg)", {{"tilt", "edge noise"}}},
      {"yaw.png", "(c) error vs yaw (about the axial axis)", "yaw (deg)", {{"yaw", "edge noise"}}},
      {"points.png", "(d) error vs number of edge points", "edge points", {{"points", "edge noise"}}},
      {"calibration.png",
       "(e) error from a " + Fixed(o.calibration_error_deg, 1) + " deg calibration rotation error, no noise",
       "target depth (mm)",
       {{"calibration-alpha", "alpha (camera x)"}, {"calibration-beta", "beta (camera y)"},
        {"calibration-gamma", "gamma (camera z)"}}},
  };
  for (const Curve& c : curves) {
    report::PlotSpec spec;
    spec.title = c.title;
    spec.x = {c.x_label, std::nullopt, std::nullopt, false};
    spec.y = {"target error, RMS (mm)", 0.0, std::nullopt, false};
    for (const auto& [scenario, legend] : c.series) spec.series.push_back(SeriesOf(rows, scenario, legend));
    page.AddFigure(c.file, c.title, [spec](const std::filesystem::path& png) { report::WritePlotPng(png, spec); });
  }
  return page;
}

}  // namespace calbench::track_needle
