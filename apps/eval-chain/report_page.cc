#include "apps/eval-chain/report_page.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace calbench {
namespace {

using chain::ChainEvaluation;
using chain::ChainLog;

const report::Rgb kColours[3] = {{31, 119, 180}, {214, 39, 40}, {44, 160, 44}};

std::string Fixed(double v, int digits) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// Tracker (solid line) against robot (dots) per coordinate, as the paper
// draws Figs. 20 and 21; values per sample number.
report::PlotSpec TrackingPlot(const std::string& title, const std::string& y_label,
                              const std::vector<std::string>& names, const std::vector<int>& index,
                              const std::vector<Eigen::Vector3d>& tracker, const std::vector<Eigen::Vector3d>& robot) {
  report::PlotSpec p;
  p.title = title;
  p.x.label = "sample";
  p.y.label = y_label;
  for (int k = 0; k < 3; ++k) {
    report::Series t{names[size_t(k)] + " tracker", {}, {}, {}, report::Mark::kLine, kColours[k], 2};
    report::Series r{names[size_t(k)] + " robot", {}, {}, {}, report::Mark::kPoints, kColours[k], 3};
    for (size_t i = 0; i < index.size(); ++i) {
      t.x.push_back(index[i]), t.y.push_back(tracker[i][k]);
      r.x.push_back(index[i]), r.y.push_back(robot[i][k]);
    }
    p.series.push_back(t);
    p.series.push_back(r);
  }
  return p;
}

void RobotFigures(const ChainLog& log, const chain::RobotChainEvaluation& r, ChainFigures& f) {
  const chain::ChainSolution& s = r.preferred();
  const RigidTransform T_image_robot = s.T_robot_image.inverse();
  std::vector<int> index;
  std::vector<Eigen::Vector3d> p_tracker, p_robot, a_tracker, a_robot;
  std::vector<RigidTransform> robot_in_image;
  for (const chain::RobotChainSample& x : log.robot) {
    if (x.jump) continue;
    index.push_back(x.index);
    robot_in_image.push_back(T_image_robot * x.T_robot_wrist * s.T_wrist_marker);
  }
  std::vector<Eigen::Matrix3d> rotations;
  for (const RigidTransform& T : robot_in_image) rotations.push_back(T.rotation());
  const Eigen::Matrix3d mean = AverageRotations(rotations);
  size_t k = 0;
  for (const chain::RobotChainSample& x : log.robot) {
    if (x.jump) continue;
    p_tracker.push_back(x.T_image_marker.translation());
    p_robot.push_back(robot_in_image[k].translation());
    a_tracker.push_back(chain::RelativeAngles(mean, x.T_image_marker.rotation()));
    a_robot.push_back(chain::RelativeAngles(mean, robot_in_image[k].rotation()));
    ++k;
  }
  f.plots.push_back({"fig20_position.png",
                     TrackingPlot("x, y, z in the image frame (Fig. 20): tracker lines, robot dots (" + s.method + ")",
                                  "position (mm)", {"x", "y", "z"}, index, p_tracker, p_robot)});
  f.plots.push_back({"fig21_orientation.png",
                     TrackingPlot("theta, phi, psi about the mean pose (Fig. 21): tracker lines, robot dots",
                                  "angle (rad)", {"theta", "phi", "psi"}, index, a_tracker, a_robot)});
  report::PlotSpec e;
  e.title = "Chain error |E| position per sample (" + s.method + "; jumps excluded)";
  e.x.label = "sample";
  e.y.label = "position error (mm)";
  report::Series err{"|position of E|", {}, {}, {}, report::Mark::kLineAndPoints, kColours[0], 2};
  for (const chain::SampleError& x : r.preferred_errors()) err.x.push_back(x.index), err.y.push_back(x.position.norm());
  e.series.push_back(err);
  e.bands.push_back({"95th percentile " + Fixed(r.preferred_table().p95_position_error, 2) + " mm", 0,
                     r.preferred_table().p95_position_error, report::Rgb{198, 219, 239}});
  f.plots.push_back({"chain_error.png", e});
}

void StageFigures(const ChainLog& log, const chain::StageStepsResult& r, ChainFigures& f) {
  report::VectorFieldSpec v;
  v.title = "Segmented points to estimated intersections (Fig. 11b)";
  v.x.label = "lateral x (mm)";
  v.y.label = "depth y (mm)";
  v.y.reversed = true;  // depth down, as the B-mode image
  report::ArrowGroup g{"segmented point to estimated intersection", {}, kColours[1]};
  for (size_t i = 0; i < log.stage.size(); ++i)
    g.arrows.push_back({log.stage[i].segmented, r.estimated[i] - log.stage[i].segmented});
  v.groups.push_back(g);
  f.fields.push_back({"fig11_error_map.png", v});
  report::PlotSpec p;
  p.title = "Intersection error per stage position";
  p.x.label = "stage position (mm)";
  p.y.label = "error (mm)";
  report::Series s{"|estimated - segmented|", {}, {}, {}, report::Mark::kPoints, kColours[0], 4};
  for (size_t i = 0; i < log.stage.size(); ++i) s.x.push_back(log.stage[i].stage_mm), s.y.push_back(r.errors[i]);
  p.series.push_back(s);
  p.bands.push_back({"mean +- std " + Fixed(r.error.mean, 2) + " +- " + Fixed(r.error.std, 2) + " mm",
                     r.error.mean - r.error.std, r.error.mean + r.error.std, report::Rgb{198, 219, 239}});
  f.plots.push_back({"stage_errors.png", p});
}

void GridFigures(const ChainLog& log, const chain::GridResult& r, ChainFigures& f) {
  report::HeatMapSpec m;
  m.title = "Tip error in each hole of the grid";
  m.x.label = "hole column";
  m.y.label = "hole row";
  m.grid.cols = log.layout.cols;
  m.grid.rows = log.layout.rows;
  m.grid.x_min = -0.5, m.grid.x_max = log.layout.cols - 0.5;
  m.grid.y_min = -0.5, m.grid.y_max = log.layout.rows - 0.5;
  m.grid.values.assign(size_t(log.layout.rows * log.layout.cols), NAN);
  for (size_t i = 0; i < log.grid.size(); ++i) m.grid.at(log.grid[i].col, log.grid[i].row) = r.errors[i].norm();
  m.value_label = "tip error (mm)";
  m.value_min = 0;
  f.maps.push_back({"grid_error_map.png", m});
}

void PivotFigures(const ChainLog& log, const chain::PivotResult& r, ChainFigures& f) {
  report::PlotSpec p;
  p.title = "Pivot test: axis-to-pivot distance and pivot residual per pose";
  p.x.label = "sample";
  p.y.label = "distance (mm)";
  report::Series a{"axis to pivot (paper)", {}, {}, {}, report::Mark::kLineAndPoints, kColours[0], 2};
  report::Series b{"|R tip + t - pivot|", {}, {}, {}, report::Mark::kLineAndPoints, kColours[1], 2};
  for (size_t i = 0; i < log.pivot.size(); ++i) {
    a.x.push_back(log.pivot[i].index), a.y.push_back(r.line_residuals[i]);
    b.x.push_back(log.pivot[i].index), b.y.push_back(r.residuals[i]);
  }
  p.series = {a, b};
  f.plots.push_back({"pivot_residuals.png", p});
}

// The budget as bars (figures.h has no bar chart: each bar is a thick
// vertical line from 0): one per source, then the predicted total and the
// measured RMS beside it.
// A source's name without its parenthesised detail (the budget table on the
// page gives it in full).
std::string ShortSource(const std::string& source) { return source.substr(0, source.find(" (")); }

report::BarChartSpec BudgetBars(const chain::ErrorBudget& b) {
  report::BarChartSpec p;
  p.title = "Error budget: predicted RMS per source, in all, and measured";
  p.value_label = "RMS error (mm)";
  p.unit = "mm";
  const report::Rgb calibration{31, 119, 180}, noise{127, 127, 127}, predicted{255, 127, 14}, measured{214, 39, 40};
  for (const chain::BudgetTerm& t : b.terms)
    p.bars.push_back({ShortSource(t.source), t.rms_mm, t.common ? calibration : noise});
  p.bars.push_back({"predicted (all sources)", b.predicted_rms_mm, predicted});
  p.bars.push_back({"measured", b.measured_rms_mm, measured});
  return p;
}

}  // namespace

ChainFigures MakeChainFigures(const ChainLog& log, const ChainEvaluation& e) {
  ChainFigures f;
  if (e.robot) RobotFigures(log, *e.robot, f);
  if (e.stage) StageFigures(log, *e.stage, f);
  if (e.grid) GridFigures(log, *e.grid, f);
  if (e.pivot) PivotFigures(log, *e.pivot, f);
  if (e.budget) f.bars.push_back({"error_budget.png", BudgetBars(*e.budget)});
  return f;
}

report::ReportWritten WriteChainReport(const std::filesystem::path& dir, const ChainLog& log,
                                       const ChainEvaluation& e, bool force) {
  report::HtmlReport page("eval-chain: " + std::string(chain::ToString(log.protocol)) + " evaluation of " + log.source);
  page.AddSection("Test conditions");
  std::string conditions = std::to_string(log.size()) + " samples.";
  for (const auto& [key, value] : log.conditions.items())
    conditions += " " + key + ": " + (value.is_string() ? value.get<std::string>() : value.dump()) + ".";
  page.AddParagraph(conditions);
  page.AddSection("Figures");
  for (const chain::FigureTable& t : chain::EvaluationTables(log, e)) page.AddTable({t.caption, t.header, t.rows});
  if (e.robot && !e.robot->joint_unavailable.empty())
    page.AddParagraph("The joint AX = ZB solve could not run: " + e.robot->joint_unavailable);
  if (!e.budget) page.AddParagraph(std::string(chain::kNoBudgetReason) + ".");
  const ChainFigures f = MakeChainFigures(log, e);
  page.AddSection("Plots");
  for (const auto& [name, spec] : f.plots)
    page.AddFigure(name, spec.title, [spec](const std::filesystem::path& png) { report::WritePlotPng(png, spec); });
  for (const auto& [name, spec] : f.fields)
    page.AddFigure(name, spec.title, [spec](const std::filesystem::path& png) { report::WriteVectorFieldPng(png, spec); });
  for (const auto& [name, spec] : f.maps)
    page.AddFigure(name, spec.title, [spec](const std::filesystem::path& png) { report::WriteHeatMapPng(png, spec); });
  for (const auto& [name, spec] : f.bars)
    page.AddFigure(name, spec.title, [spec](const std::filesystem::path& png) { report::WriteBarChartPng(png, spec); });
  return page.Write(dir, {.force = force});
}

}  // namespace calbench
