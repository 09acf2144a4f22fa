#include "apps/cal-marker/analyze.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "apps/cal-marker/app_common.h"
#include "libcal/report/figures.h"

namespace calbench::markerapp {
namespace {

namespace fs = std::filesystem;
constexpr double kTwoPi = 2 * std::numbers::pi;
constexpr double kInf = std::numeric_limits<double>::infinity();

double Rms(const std::vector<double>& v) {
  double sum = 0;
  for (double x : v) sum += x * x;
  return v.empty() ? 0 : std::sqrt(sum / double(v.size()));
}

std::string Angle(double theta) { return Num(theta, 4) + " rad (" + Num(theta * 180 / std::numbers::pi, 1) + " deg)"; }

std::string ConstraintLine(const ConstraintResult& r) {
  std::string line = "  " + std::to_string(r.number) + ". " + r.name + ": ";
  if (!r.applies) return line + "not applicable";
  line += std::string(r.satisfied ? "ok" : "VIOLATED") + ", value " + Num(r.value, 4) + " (limit " +
          Num(r.limit, 4) + ")";
  switch (r.number) {
    case 1: line += ", highest ridge at theta " + Angle(r.theta) + ", lowest at " + Angle(r.alpha); break;
    case 3:
    case 4: line += ", at theta " + Angle(r.theta) + " against alpha " + Angle(r.alpha); break;
    case 7: line += ", between the jumps at " + Angle(r.theta) + " and " + Angle(r.alpha); break;
    default: line += ", at theta " + Angle(r.theta); break;
  }
  if (r.ridge >= 0 && (r.number == 2 || r.number == 5 || r.number == 6))
    line += (r.number == 2 ? ", ridges " + std::to_string(r.ridge) + "-" : ", ridge ") + std::to_string(r.ridge + 1);
  return line;
}

}  // namespace

std::vector<std::string> MarkerFixtureIds(const fs::path& fixtures_dir) {
  std::vector<std::string> ids;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(fixtures_dir / "markers", ec))
    if (e.path().extension() == ".json") ids.push_back(e.path().stem().string());
  std::sort(ids.begin(), ids.end());
  return ids;
}

MarkerShape LoadShapeArgument(const std::string& arg, const fs::path& fixtures_dir) {
  const bool is_path = arg.find('/') != std::string::npos || arg.ends_with(".json");
  if (is_path) return ReadMarkerShapeFile(arg);  // DocumentError names a missing or bad file
  const fs::path file = fixtures_dir / "markers" / (arg + ".json");
  if (!fs::is_regular_file(file)) {
    std::string ids;
    for (const std::string& id : MarkerFixtureIds(fixtures_dir)) ids += (ids.empty() ? "" : ", ") + id;
    throw ShapeArgumentError("marker shape '" + arg + "': not a fixture id (" + file.string() +
                             " does not exist) and not a file; the ids are: " + ids +
                             " (give a file as a path, e.g. ./" + arg + ".json)");
  }
  return ReadMarkerShapeFile(file.string());
}

BoundRow BoundAt(int n, double h, double s, double q) {
  BoundRow row{n, kInf, kInf, true};
  try {
    row.bound = EpsThetaLowerBound({n, h, s, q, true});
    row.bound_uncorrected = EpsThetaLowerBound({n, h, s, q, false});
  } catch (const std::invalid_argument&) {
    row.feasible = false;  // h^ <= 0: n ridges s apart do not fit in h
  }
  return row;
}

ShapeAnalysis AnalyseShape(const MarkerShape& shape, const AnalyzeOptions& o) {
  ShapeAnalysis a;
  a.constraints = CheckConstraints(shape, o.limits);
  a.curve = SampleErrorFactors(shape, o.samples);
  a.summary = SummariseErrorFactors(a.curve);
  a.eps_t_rms = Rms(a.curve.eps_t);
  a.eps_theta_rms = Rms(a.curve.eps_theta);
  const double wt = o.omega_theta, wtt = o.omega_t;
  a.cost_j = DesignCost(shape, [wt](double) { return wt; }, [wtt](double) { return wtt; }, o.samples);
  a.arc_length = ProjectedArcLength(shape);
  for (int n = 2; n <= 5; ++n) a.bounds.push_back(BoundAt(n, o.limits.h, o.limits.s, o.limits.q));
  return a;
}

std::vector<std::string> AnalysisLines(const MarkerShape& shape, const AnalyzeOptions& o, const ShapeAnalysis& a) {
  std::vector<std::string> lines;
  const std::vector<double> jumps = shape.Discontinuities();
  lines.push_back("marker shape " + shape.name() + ": " + std::to_string(shape.ridges()) + " ridges, " +
                  std::to_string(shape.pieces().size()) + " piece(s), " + std::to_string(jumps.size()) +
                  " discontinuit" + (jumps.size() == 1 ? "y" : "ies"));
  lines.push_back("design constraints (h " + Num(o.limits.h, 2) + " mm, s " + Num(o.limits.s, 2) + " mm, q " +
                  Num(o.limits.q, 2) + " mm" + (o.limits.p ? ", p " + Num(*o.limits.p, 2) + " mm/rad^2" : "") +
                  (o.limits.d ? ", d " + Num(*o.limits.d, 2) + " mm/rad" : "") +
                  (o.limits.e ? ", e " + Num(*o.limits.e, 3) + " rad" : "") + "):");
  for (const ConstraintResult& r : a.constraints.results) lines.push_back(ConstraintLine(r));
  const ErrorFactorSummary& s = a.summary;
  lines.push_back("error factors (eqs. 20-21, " + std::to_string(a.curve.theta.size()) + " samples over the turn):");
  lines.push_back("  eps_t:     max " + Num(s.eps_t_max, 4) + ", RMS " + Num(a.eps_t_rms, 4) + ", min " +
                  Num(s.eps_t_min, 4));
  lines.push_back("  eps_theta: max " + Num(s.eps_theta_max, 4) + " rad/mm at theta " +
                  Angle(s.theta_at_eps_theta_max) + ", RMS " + Num(a.eps_theta_rms, 4) + ", min " +
                  Num(s.eps_theta_min, 4));
  lines.push_back("cost J (eq. 22, omega_theta " + Num(o.omega_theta, 3) + ", omega_t " + Num(o.omega_t, 3) +
                  "): " + Num(a.cost_j, 4));
  lines.push_back("projected arc length Omega (eq. 26): " + Num(a.arc_length, 3) + " mm (2 pi / Omega = " +
                  Num(kTwoPi / a.arc_length, 4) + ")");
  lines.push_back("lower bound on ||eps_theta||_inf (eqs. 35-36, h " + Num(o.limits.h, 2) + " mm, s " +
                  Num(o.limits.s, 2) + " mm, q " + Num(o.limits.q, 2) + " mm):");
  for (const BoundRow& b : a.bounds) {
    lines.push_back("  n = " + std::to_string(b.n) + ": " +
                    (b.feasible ? Num(b.bound, 4) + " (without the empirical h^ correction " +
                                      Num(b.bound_uncorrected, 4) + ")"
                                : std::string("no marker of this many ridges fits in h")) +
                    (b.n == shape.ridges() ? "  <- this shape: " + Num(s.eps_theta_max, 4) : ""));
  }
  return lines;
}

std::string ErrorFactorCsv(const ErrorFactorCurve& c) {
  std::string out = "theta_rad,eps_t,eps_theta\n";
  char b[128];
  for (std::size_t k = 0; k < c.theta.size(); ++k) {
    std::snprintf(b, sizeof b, "%.9g,%.9g,%.9g\n", c.theta[k], c.eps_t[k], c.eps_theta[k]);
    out += b;
  }
  return out;
}

std::vector<double> BoundLengths() {
  std::vector<double> h;
  for (double v = 4; v <= 20 + 1e-9; v += 0.25) h.push_back(v);
  return h;
}

std::string BoundCsv(double s, double q) {
  std::string out = "n,h_mm,eps_theta_bound,eps_theta_bound_uncorrected\n";
  char b[128];
  for (int n = 2; n <= 5; ++n) {
    for (double h : BoundLengths()) {
      const BoundRow r = BoundAt(n, h, s, q);
      if (!r.feasible) continue;
      std::snprintf(b, sizeof b, "%d,%.6g,%.9g,%.9g\n", n, h, r.bound, r.bound_uncorrected);
      out += b;
    }
  }
  return out;
}

report::HtmlReport AnalysisReport(const MarkerShape& shape, const AnalyzeOptions& o, const ShapeAnalysis& a) {
  report::HtmlReport page("Marker design analysis: " + shape.name());
  const std::vector<std::string> lines = AnalysisLines(shape, o, a);
  page.AddSection("Summary");
  page.AddParagraph(lines.front() + ". Equations and figures refer to Stoll, Ren, Dupont, IEEE TMI 31(3), 2012.");
  report::Table constraints{"Design constraints (Section II-A)", {"#", "constraint", "verdict", "value", "limit", "theta (rad)", "alpha (rad)"}, {}};
  for (const ConstraintResult& r : a.constraints.results) {
    const bool angles2 = r.number == 1 || r.number == 3 || r.number == 4 || r.number == 7;
    constraints.rows.push_back({std::to_string(r.number), r.name,
                                !r.applies ? "n/a" : r.satisfied ? "ok" : "VIOLATED",
                                r.applies ? Num(r.value, 4) : "", r.applies ? Num(r.limit, 4) : "",
                                r.applies ? Num(r.theta, 4) : "", r.applies && angles2 ? Num(r.alpha, 4) : ""});
  }
  page.AddTable(constraints);
  report::Table factors{"Error factors, cost and arc length", {"quantity", "value"}, {}};
  factors.rows = {{"eps_t max / RMS / min", Num(a.summary.eps_t_max, 4) + " / " + Num(a.eps_t_rms, 4) + " / " +
                                                Num(a.summary.eps_t_min, 4)},
                  {"eps_theta max / RMS / min (rad/mm)", Num(a.summary.eps_theta_max, 4) + " / " +
                                                             Num(a.eps_theta_rms, 4) + " / " +
                                                             Num(a.summary.eps_theta_min, 4)},
                  {"theta of the eps_theta maximum (rad)", Num(a.summary.theta_at_eps_theta_max, 4)},
                  {"cost J (eq. 22)", Num(a.cost_j, 4)},
                  {"projected arc length Omega (eq. 26, mm)", Num(a.arc_length, 3)}};
  page.AddTable(factors);

  page.AddSection("Error factors over the turn (Fig. 7)");
  // y range: the curves' finite values up to 4x the RMS, so one peak near a
  // point where f' is almost parallel to u does not flatten the rest.
  const double cap = std::max(4 * std::max(a.eps_theta_rms, a.eps_t_rms), 1.0);
  const double jump = 0.25 * cap;
  report::PlotSpec fig7;
  fig7.title = "Error factors of " + shape.name() + " (eqs. 20-21)";
  fig7.x = {"theta (rad)", 0.0, kTwoPi};
  fig7.y = {"error factor (eps_theta rad/mm; eps_t mm/mm)", 0.0, std::nullopt};
  for (report::Series& s : SplitSeries("eps_theta", a.curve.theta, a.curve.eps_theta, jump, {200, 40, 40}, cap))
    fig7.series.push_back(std::move(s));
  for (report::Series& s : SplitSeries("eps_t", a.curve.theta, a.curve.eps_t, jump, {30, 90, 200}, cap))
    fig7.series.push_back(std::move(s));
  page.AddParagraph("delta theta = eps_theta delta l and delta t = eps_t delta l for independent ridge noise "
                    "delta l (eqs. 20-21). eps_theta peaks where f' is small (where the projected curve moves "
                    "slowly with theta). Values above " + Num(cap, 2) + " are not drawn.");
  page.AddFigure("error_factors.png", "eps_theta(theta) and eps_t(theta) (as Fig. 7 of the paper)",
                 [fig7](const fs::path& png) { report::WritePlotPng(png, fig7); });

  page.AddSection("Lower bound on ||eps_theta||_inf (Fig. 16)");
  report::Table bounds{"At h = " + Num(o.limits.h, 2) + " mm, s = " + Num(o.limits.s, 2) + " mm, q = " +
                           Num(o.limits.q, 2) + " mm",
                       {"n", "bound (corrected h^)", "bound (uncorrected)"}, {}};
  for (const BoundRow& b : a.bounds)
    bounds.rows.push_back({std::to_string(b.n), b.feasible ? Num(b.bound, 4) : "does not fit",
                           b.feasible ? Num(b.bound_uncorrected, 4) : "does not fit"});
  page.AddTable(bounds);
  constexpr double kBoundCap = 3;
  report::PlotSpec fig16;
  fig16.title = "Minimum achievable ||eps_theta||_inf (s = " + Num(o.limits.s, 2) + " mm, q = " +
                Num(o.limits.q, 2) + " mm)";
  fig16.x = {"marker length h (mm)", BoundLengths().front(), BoundLengths().back()};
  fig16.y = {"||eps_theta||_inf lower bound (rad/mm)", 0.0, kBoundCap};
  const report::Rgb colours[4] = {{30, 90, 200}, {200, 40, 40}, {40, 150, 60}, {150, 60, 170}};
  for (int n = 2; n <= 5; ++n) {
    report::Series s{"n = " + std::to_string(n), {}, {}, {}, report::Mark::kLine, colours[n - 2], 2};
    for (double h : BoundLengths()) {
      const BoundRow r = BoundAt(n, h, o.limits.s, o.limits.q);
      if (r.feasible && r.bound <= kBoundCap) s.x.push_back(h), s.y.push_back(r.bound);
    }
    if (s.x.size() > 1) fig16.series.push_back(std::move(s));
  }
  if (a.summary.eps_theta_max <= kBoundCap && shape.ridges() <= 5)
    fig16.series.push_back({shape.name() + " (n = " + std::to_string(shape.ridges()) + ", h " +
                                Num(a.constraints.Get(1).value, 2) + " mm)",
                            {a.constraints.Get(1).value}, {a.summary.eps_theta_max}, {}, report::Mark::kPoints,
                            report::Rgb{0, 0, 0}, 10});
  page.AddParagraph("Eqs. (35)-(36): 2 pi / Omega_max, with the paper's empirical correction h^ = h - (n - 1)(s - "
                    "q / sqrt 2) for n >= 3 (for n = 2 the path has no width). The point is this shape's "
                    "||eps_theta||_inf at its length.");
  page.AddFigure("eps_theta_bound.png", "lower bound on ||eps_theta||_inf over the marker length, n = 2..5 (as Fig. 16)",
                 [fig16](const fs::path& png) { report::WritePlotPng(png, fig16); });
  return page;
}

}  // namespace calbench::markerapp
