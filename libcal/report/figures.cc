// The one place calbench calls VTK: charts (vtkChartXY in a vtkContextView)
// and 3-D scenes (vtkRenderer), both rendered offscreen and written with
// vtkWindowToImageFilter + vtkPNGWriter.
#include "libcal/report/figures.h"

#include <vtkActor.h>
#include <vtkAxesActor.h>
#include <vtkAxis.h>
#include <vtkBrush.h>
#include <vtkBillboardTextActor3D.h>
#include <vtkCamera.h>
#include <vtkCaptionActor2D.h>
#include <vtkCellArray.h>
#include <vtkChartHistogram2D.h>
#include <vtkChartLegend.h>
#include <vtkChartXY.h>
#include <vtkColorLegend.h>
#include <vtkColorTransferFunction.h>
#include <vtkContextScene.h>
#include <vtkContextView.h>
#include <vtkContourFilter.h>
#include <vtkCubeAxesActor.h>
#include <vtkDoubleArray.h>
#include <vtkImageData.h>
#include <vtkMatrix4x4.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>
#include <vtkPen.h>
#include <vtkPNGWriter.h>
#include <vtkPlaneSource.h>
#include <vtkPlotArea.h>
#include <vtkPlotBar.h>
#include <vtkPlotLine.h>
#include <vtkPlotPoints.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkSphereSource.h>
#include <vtkStringArray.h>
#include <vtkTable.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkTransform.h>
#include <vtkVertexGlyphFilter.h>
#include <vtkWindowToImageFilter.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <limits>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace calbench::report {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Colour-blind-safe qualitative palette (Okabe-Ito, black last).
constexpr Rgb kPalette[] = {{0, 114, 178}, {213, 94, 0},  {0, 158, 115}, {204, 121, 167},
                            {230, 159, 0}, {86, 180, 233}, {120, 120, 120}, {0, 0, 0}};

Rgb PaletteColor(std::size_t i) { return kPalette[i % std::size(kPalette)]; }

// c blended over white: share of c.
Rgb Tint(Rgb c, double share) {
  auto mix = [&](unsigned char v) { return static_cast<unsigned char>(std::lround(255 - share * (255 - v))); };
  return {mix(c.r), mix(c.g), mix(c.b)};
}

// ---- output -----------------------------------------------------------------

// VTK aborts the process when it cannot open the X display; say why first.
void RequireDisplay(const fs::path& png) {
  const char* display = std::getenv("DISPLAY");
  if (display == nullptr || *display == '\0') {
    throw FigureError(png.string() + ": cannot render: no X display ($DISPLAY is unset); VTK 9.1 on "
                      "Debian renders offscreen through X11/GLX only (the tools start Xvfb, see "
                      "rigs/display)");
  }
}

void CheckSize(const fs::path& png, FigureSize size) {
  if (size.width < 64 || size.height < 64 || size.width > 8192 || size.height > 8192) {
    throw FigureError(png.string() + ": figure size " + std::to_string(size.width) + "x" +
                      std::to_string(size.height) + " px is outside 64..8192");
  }
}

void WritePng(vtkRenderWindow* window, const fs::path& png) {
  window->Render();
  vtkNew<vtkWindowToImageFilter> grab;
  grab->SetInput(window);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  grab->Update();
  vtkNew<vtkPNGWriter> writer;
  writer->SetFileName(png.c_str());
  writer->SetInputConnection(grab->GetOutputPort());
  writer->Write();
  if (writer->GetErrorCode() != 0 || !fs::exists(png)) {
    throw FigureError(png.string() + ": could not write the PNG file");
  }
}

// ---- charts -----------------------------------------------------------------

void StyleText(vtkTextProperty* p, int size, bool bold = false) {
  p->SetFontSize(size);
  p->SetBold(bold);
  p->SetColor(0.1, 0.1, 0.1);
}

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void Add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool Empty() const { return !(lo <= hi); }
};

// Fixes the axis to [min, max] (given, or the data's with a margin),
// inverted when asked.
void ApplyAxis(vtkAxis* axis, const Axis& a, Range data, double margin = 0.04) {
  if (data.Empty()) data = {0, 1};
  if (data.hi - data.lo < 1e-12 * std::max(1.0, std::abs(data.hi))) {
    const double d = std::max(1e-9, 0.5 * std::abs(data.hi));
    data = {data.lo - d, data.hi + d};
  }
  const double pad = margin * (data.hi - data.lo);
  const double lo = a.min.value_or(data.lo - pad);
  const double hi = a.max.value_or(data.hi + pad);
  axis->SetBehavior(vtkAxis::FIXED);
  if (a.reversed) axis->SetRange(hi, lo);
  else axis->SetRange(lo, hi);
  axis->SetTitle(a.label);
  StyleText(axis->GetTitleProperties(), 16, true);
  StyleText(axis->GetLabelProperties(), 14);
  axis->GetGridPen()->SetColor(220, 220, 220);
}

void StyleChart(vtkChartXY* chart, const std::string& title) {
  chart->SetTitle(title);
  StyleText(chart->GetTitleProperties(), 19, true);
  chart->SetShowLegend(true);
  vtkChartLegend* legend = chart->GetLegend();
  StyleText(legend->GetLabelProperties(), 14);
  legend->GetBrush()->SetColor(255, 255, 255, 220);
  legend->SetHorizontalAlignment(vtkChartLegend::RIGHT);
  legend->SetVerticalAlignment(vtkChartLegend::TOP);
}

void RenderChart(vtkChartXY* chart, FigureSize size, const fs::path& png) {
  vtkNew<vtkContextView> view;
  view->GetRenderWindow()->SetOffScreenRendering(1);
  view->GetRenderWindow()->SetSize(size.width, size.height);
  view->GetRenderer()->SetBackground(1, 1, 1);
  view->GetScene()->AddItem(chart);
  WritePng(view->GetRenderWindow(), png);
}

vtkSmartPointer<vtkTable> MakeTable(const std::vector<std::string>& names,
                                    const std::vector<const std::vector<double>*>& columns) {
  auto table = vtkSmartPointer<vtkTable>::New();
  for (const std::string& n : names) {
    vtkNew<vtkDoubleArray> a;
    a->SetName(n.c_str());
    table->AddColumn(a);
  }
  const std::size_t rows = columns.empty() ? 0 : columns[0]->size();
  table->SetNumberOfRows(vtkIdType(rows));
  for (std::size_t c = 0; c < columns.size(); ++c)
    for (std::size_t r = 0; r < rows; ++r) table->SetValue(vtkIdType(r), vtkIdType(c), (*columns[c])[r]);
  return table;
}

void SetColor(vtkPlot* plot, Rgb c, unsigned char alpha = 255) { plot->SetColor(c.r, c.g, c.b, alpha); }

// Separate segments (error bars, arrows, contour pieces) in one plot:
// vtkPlotLine without PolyLine joins points 0-1, 2-3, ...
void AddSegments(vtkChartXY* chart, const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& segments,
                 Rgb color, float width, const std::string& legend) {
  if (segments.empty()) return;
  std::vector<double> x, y;
  for (const auto& [a, b] : segments) {
    x.insert(x.end(), {a.x(), b.x()});
    y.insert(y.end(), {a.y(), b.y()});
  }
  auto* plot = vtkPlotLine::SafeDownCast(chart->AddPlot(vtkChart::LINE));
  plot->SetInputData(MakeTable({"x", legend.empty() ? "segments" : legend}, {&x, &y}), 0, 1);
  plot->SetPolyLine(false);
  plot->SetMarkerStyle(vtkPlotPoints::NONE);
  SetColor(plot, color);
  plot->SetWidth(width);
  plot->SetLabel(legend);
  plot->SetLegendVisibility(!legend.empty());
}

void AddPolyline(vtkChartXY* chart, const Polyline& line, Rgb color) {
  std::vector<double> x, y;
  for (const auto& p : line.points) {
    x.push_back(p.x());
    y.push_back(p.y());
  }
  if (line.closed && !line.points.empty()) {
    x.push_back(line.points.front().x());
    y.push_back(line.points.front().y());
  }
  auto* plot = vtkPlotLine::SafeDownCast(chart->AddPlot(vtkChart::LINE));
  plot->SetInputData(MakeTable({"x", line.name.empty() ? "line" : line.name}, {&x, &y}), 0, 1);
  plot->SetMarkerStyle(vtkPlotPoints::NONE);
  SetColor(plot, line.color.value_or(color));
  plot->SetWidth(line.width);
  plot->SetLabel(line.name);
  plot->SetLegendVisibility(!line.name.empty());
}

void AddSeries(vtkChartXY* chart, const Series& s, Rgb color) {
  if (!s.y_error.empty()) {
    std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> bars;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      bars.push_back({{s.x[i], s.y[i] - s.y_error[i]}, {s.x[i], s.y[i] + s.y_error[i]}});
    }
    AddSegments(chart, bars, color, std::max(1.0f, s.width * 0.75f), "");
  }
  const bool line = s.mark != Mark::kPoints;
  auto* plot = vtkPlotPoints::SafeDownCast(chart->AddPlot(line ? vtkChart::LINE : vtkChart::POINTS));
  plot->SetInputData(MakeTable({"x", s.name.empty() ? "y" : s.name}, {&s.x, &s.y}), 0, 1);
  SetColor(plot, color);
  plot->SetWidth(s.width);
  plot->SetMarkerStyle(s.mark == Mark::kLine ? vtkPlotPoints::NONE : vtkPlotPoints::CIRCLE);
  plot->SetMarkerSize(std::max(4.0f, 3 * s.width));
  plot->SetLabel(s.name);
  plot->SetLegendVisibility(!s.name.empty());
}

void CheckSeries(const fs::path& png, const Series& s) {
  if (s.x.size() != s.y.size() || (!s.y_error.empty() && s.y_error.size() != s.x.size())) {
    throw FigureError(png.string() + ": series '" + s.name + "' has " + std::to_string(s.x.size()) +
                      " x, " + std::to_string(s.y.size()) + " y and " + std::to_string(s.y_error.size()) +
                      " error values; they must match");
  }
}

// ---- colour maps ---------------------------------------------------------------

// Viridis, sampled: perceptually uniform, readable in grey.
vtkSmartPointer<vtkColorTransferFunction> Viridis(double lo, double hi) {
  static constexpr double kStops[][3] = {{0.267, 0.005, 0.329}, {0.283, 0.141, 0.458}, {0.254, 0.265, 0.530},
                                         {0.207, 0.372, 0.553}, {0.164, 0.471, 0.558}, {0.128, 0.567, 0.551},
                                         {0.135, 0.659, 0.518}, {0.267, 0.749, 0.441}, {0.478, 0.821, 0.318},
                                         {0.741, 0.873, 0.150}, {0.993, 0.906, 0.144}};
  auto f = vtkSmartPointer<vtkColorTransferFunction>::New();
  const int n = int(std::size(kStops));
  if (!(hi > lo)) hi = lo + 1;
  for (int i = 0; i < n; ++i) {
    f->AddRGBPoint(lo + (hi - lo) * i / (n - 1), kStops[i][0], kStops[i][1], kStops[i][2]);
  }
  f->SetNanColor(1, 1, 1);
  f->ClampingOn();
  return f;
}

// Grey levels from black at lo to white at hi: an image (B-mode, a camera
// frame) drawn as itself, so coloured overlays stand out on it.
vtkSmartPointer<vtkColorTransferFunction> GreyScale(double lo, double hi) {
  auto f = vtkSmartPointer<vtkColorTransferFunction>::New();
  if (!(hi > lo)) hi = lo + 1;
  f->AddRGBPoint(lo, 0, 0, 0);
  f->AddRGBPoint(hi, 1, 1, 1);
  f->SetNanColor(1, 0, 1);
  f->ClampingOn();
  return f;
}

Range GridRange(const Grid& g) {
  Range r;
  for (double v : g.values) r.Add(v);
  return r;
}

void CheckGrid(const fs::path& png, const Grid& g) {
  if (g.cols < 2 || g.rows < 2 || g.values.size() != std::size_t(g.cols) * std::size_t(g.rows) ||
      !(g.x_max > g.x_min) || !(g.y_max > g.y_min)) {
    throw FigureError(png.string() + ": the grid must have at least 2x2 cells, cols x rows values and "
                      "a positive extent");
  }
}

// One cell per value, for vtkPlotHistogram2D (draws cell i over
// origin + [i, i+1) x spacing).
vtkSmartPointer<vtkImageData> CellImage(const Grid& g) {
  auto image = vtkSmartPointer<vtkImageData>::New();
  image->SetDimensions(g.cols, g.rows, 1);
  image->SetOrigin(g.x_min, g.y_min, 0);
  image->SetSpacing((g.x_max - g.x_min) / g.cols, (g.y_max - g.y_min) / g.rows, 1);
  image->AllocateScalars(VTK_DOUBLE, 1);
  auto* p = static_cast<double*>(image->GetScalarPointer());
  std::copy(g.values.begin(), g.values.end(), p);
  return image;
}

// A heat-map chart of the grid with a colour bar titled value_label.
vtkSmartPointer<vtkChartHistogram2D> HeatMapChart(const Grid& g, const std::string& value_label, double lo,
                                                  double hi, bool grey) {
  auto chart = vtkSmartPointer<vtkChartHistogram2D>::New();
  chart->SetInputData(CellImage(g));
  if (grey) {
    chart->SetTransferFunction(GreyScale(lo, hi));
  } else {
    chart->SetTransferFunction(Viridis(lo, hi));
  }
  if (auto* bar = vtkColorLegend::SafeDownCast(chart->GetLegend())) {
    bar->SetTitle(value_label);
    StyleText(bar->GetLabelProperties(), 13);
  }
  return chart;
}

void StyleMapChart(vtkChartXY* chart, const std::string& title, const Axis& x, const Axis& y, const Grid& g) {
  chart->SetTitle(title);
  StyleText(chart->GetTitleProperties(), 19, true);
  Range rx{g.x_min, g.x_max}, ry{g.y_min, g.y_max};
  ApplyAxis(chart->GetAxis(vtkAxis::BOTTOM), x, rx, 0);
  ApplyAxis(chart->GetAxis(vtkAxis::LEFT), y, ry, 0);
  for (int a : {vtkAxis::BOTTOM, vtkAxis::LEFT}) chart->GetAxis(a)->SetGridVisible(false);
}

double RoundStep(double raw) {
  if (!(raw > 0)) return 1;
  const double e = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0})
    if (m * e >= raw * 0.999) return m * e;
  return 10 * e;
}

// The largest 1, 2 or 5 x 10^k not above raw.
double RoundDownStep(double raw) {
  if (!(raw > 0)) return 1;
  const double e = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {5.0, 2.0, 1.0})
    if (m * e <= raw * 1.001) return m * e;
  return e;
}

std::vector<double> AutoLevels(Range r, int about) {
  std::vector<double> levels;
  if (r.Empty() || r.hi <= r.lo) return levels;
  const double step = RoundStep((r.hi - r.lo) / about);
  for (double v = std::ceil(r.lo / step) * step; v < r.hi; v += step)
    if (v > r.lo) levels.push_back(v);
  return levels;
}

// Three significant digits, whole numbers in full ("1000", not "1e+03").
std::string FormatLevel(double v) {
  char buf[32];
  const bool whole = std::abs(v) >= 1 && std::abs(v) < 1e9 && v == std::round(v);
  std::snprintf(buf, sizeof buf, whole ? "%.0f" : "%.3g", v);
  return buf;
}

// ---- 3-D ---------------------------------------------------------------------------

vtkSmartPointer<vtkMatrix4x4> ToVtk(const Eigen::Matrix4d& m) {
  auto out = vtkSmartPointer<vtkMatrix4x4>::New();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out->SetElement(r, c, m(r, c));
  return out;
}

void SetActorColor(vtkActor* actor, Rgb c) { actor->GetProperty()->SetColor(c.r / 255.0, c.g / 255.0, c.b / 255.0); }

vtkSmartPointer<vtkActor> PolyDataActor(vtkPolyData* data) {
  vtkNew<vtkPolyDataMapper> mapper;
  mapper->SetInputData(data);
  auto actor = vtkSmartPointer<vtkActor>::New();
  actor->SetMapper(mapper);
  return actor;
}

void AddLabel(vtkRenderer* renderer, const std::string& text, const Eigen::Vector3d& at, Rgb color) {
  if (text.empty()) return;
  vtkNew<vtkBillboardTextActor3D> label;
  label->SetInput(text.c_str());
  label->SetPosition(at.x(), at.y(), at.z());
  StyleText(label->GetTextProperty(), 15, true);
  label->GetTextProperty()->SetColor(color.r / 255.0, color.g / 255.0, color.b / 255.0);
  renderer->AddActor(label);
}

void AddFrame(vtkRenderer* renderer, const SceneFrame& f) {
  vtkNew<vtkAxesActor> axes;
  vtkNew<vtkTransform> pose;
  pose->SetMatrix(ToVtk(f.pose.matrix()));
  axes->SetUserTransform(pose);
  axes->SetTotalLength(f.axis_length, f.axis_length, f.axis_length);
  axes->SetShaftTypeToCylinder();
  axes->SetCylinderRadius(0.03);
  axes->SetConeRadius(0.3);
  for (vtkCaptionActor2D* c : {axes->GetXAxisCaptionActor2D(), axes->GetYAxisCaptionActor2D(),
                               axes->GetZAxisCaptionActor2D()}) {
    c->GetTextActor()->SetTextScaleModeToNone();  // else the letters fill the caption box
    c->GetCaptionTextProperty()->SetFontSize(14);
    c->GetCaptionTextProperty()->SetShadow(false);
    c->GetCaptionTextProperty()->SetItalic(false);
    c->GetCaptionTextProperty()->SetColor(0.1, 0.1, 0.1);
  }
  renderer->AddActor(axes);
  AddLabel(renderer, f.name, f.pose * Eigen::Vector3d(0, 0, -0.4 * f.axis_length), {0, 0, 0});
}

void AddRectangle(vtkRenderer* renderer, const SceneRectangle& r, Rgb color) {
  vtkNew<vtkPlaneSource> plane;
  plane->SetOrigin(0, 0, 0);
  plane->SetPoint1(r.width, 0, 0);
  plane->SetPoint2(0, r.height, 0);
  plane->Update();
  auto actor = PolyDataActor(plane->GetOutput());
  actor->SetUserMatrix(ToVtk(r.pose.matrix()));
  SetActorColor(actor, color);
  actor->GetProperty()->SetOpacity(r.opacity);
  actor->GetProperty()->EdgeVisibilityOn();
  actor->GetProperty()->SetEdgeColor(0.2, 0.2, 0.2);
  actor->GetProperty()->SetLineWidth(1.5);
  renderer->AddActor(actor);
  AddLabel(renderer, r.name, r.pose * Eigen::Vector3d(r.width / 2, r.height / 2, 0), {40, 40, 40});
}

void AddPoints(vtkRenderer* renderer, const ScenePoints& p, Rgb color) {
  vtkNew<vtkPoints> points;
  for (const auto& q : p.points) points->InsertNextPoint(q.x(), q.y(), q.z());
  vtkNew<vtkPolyData> cloud;
  cloud->SetPoints(points);
  vtkNew<vtkVertexGlyphFilter> glyphs;
  glyphs->SetInputData(cloud);
  glyphs->Update();
  auto actor = PolyDataActor(glyphs->GetOutput());
  SetActorColor(actor, color);
  actor->GetProperty()->SetPointSize(p.size);
  actor->GetProperty()->RenderPointsAsSpheresOn();
  renderer->AddActor(actor);
}

void AddLines(vtkRenderer* renderer, const SceneLines& l, Rgb color) {
  vtkNew<vtkPoints> points;
  vtkNew<vtkCellArray> cells;
  for (const auto& [a, b] : l.segments) {
    const vtkIdType ids[2] = {points->InsertNextPoint(a.data()), points->InsertNextPoint(b.data())};
    cells->InsertNextCell(2, ids);
  }
  vtkNew<vtkPolyData> data;
  data->SetPoints(points);
  data->SetLines(cells);
  auto actor = PolyDataActor(data);
  SetActorColor(actor, color);
  actor->GetProperty()->SetLineWidth(l.width);
  renderer->AddActor(actor);
}

void AddEllipsoid(vtkRenderer* renderer, const SceneEllipsoid& e, Rgb color) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(0.5 * (e.covariance + e.covariance.transpose()));
  Eigen::Matrix3d axes = eig.eigenvectors();
  if (axes.determinant() < 0) axes.col(2) *= -1;  // a rotation, not a reflection
  const Eigen::Vector3d radii = e.magnification * eig.eigenvalues().cwiseMax(0).cwiseSqrt();
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = axes * radii.cwiseMax(1e-9).asDiagonal();
  m.topRightCorner<3, 1>() = e.centre;
  vtkNew<vtkSphereSource> sphere;
  sphere->SetRadius(1);
  sphere->SetThetaResolution(40);
  sphere->SetPhiResolution(24);
  sphere->Update();
  auto actor = PolyDataActor(sphere->GetOutput());
  actor->SetUserMatrix(ToVtk(m));
  SetActorColor(actor, color);
  actor->GetProperty()->SetOpacity(0.55);
  renderer->AddActor(actor);
}

vtkSmartPointer<vtkTextActor> ScreenText(const std::string& text, int size, bool bold, Rgb color) {
  auto actor = vtkSmartPointer<vtkTextActor>::New();
  actor->SetInput(text.c_str());
  StyleText(actor->GetTextProperty(), size, bold);
  actor->GetTextProperty()->SetColor(color.r / 255.0, color.g / 255.0, color.b / 255.0);
  return actor;
}

}  // namespace

// ---- plot ---------------------------------------------------------------------------

void WritePlotPng(const fs::path& png, const PlotSpec& spec) {
  RequireDisplay(png);
  CheckSize(png, spec.size);
  Range rx, ry;
  for (const Series& s : spec.series) {
    CheckSeries(png, s);
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      rx.Add(s.x[i]);
      const double e = s.y_error.empty() ? 0 : std::abs(s.y_error[i]);
      ry.Add(s.y[i] - e);
      ry.Add(s.y[i] + e);
    }
  }
  for (const Band& b : spec.bands) {
    ry.Add(b.y_low);
    ry.Add(b.y_high);
  }
  if (rx.Empty()) throw FigureError(png.string() + ": the plot has no data");
  vtkNew<vtkChartXY> chart;
  StyleChart(chart, spec.title);
  ApplyAxis(chart->GetAxis(vtkAxis::BOTTOM), spec.x, rx);
  ApplyAxis(chart->GetAxis(vtkAxis::LEFT), spec.y, ry, 0.08);
  double x_range[2];
  chart->GetAxis(vtkAxis::BOTTOM)->GetRange(x_range);
  std::size_t colour = 0;
  for (const Band& b : spec.bands) {
    std::vector<double> x, lo, hi;
    for (int i = 0; i <= 16; ++i) {
      x.push_back(x_range[0] + (x_range[1] - x_range[0]) * i / 16);
      lo.push_back(b.y_low);
      hi.push_back(b.y_high);
    }
    if (x.front() > x.back()) std::reverse(x.begin(), x.end());
    auto* area = vtkPlotArea::SafeDownCast(chart->AddPlot(vtkChart::AREA));
    area->SetInputData(MakeTable({"x", "low", "high"}, {&x, &lo, &hi}));
    area->SetInputArray(0, "x");
    area->SetInputArray(1, "low");
    area->SetInputArray(2, "high");
    // Opaque pale tint: VTK 9.1's offscreen context drops translucent areas.
    SetColor(area, Tint(b.color.value_or(PaletteColor(colour++)), 0.22));
    area->SetLabel(b.name);
  }
  for (const Series& s : spec.series) AddSeries(chart, s, s.color.value_or(PaletteColor(colour++)));
  RenderChart(chart, spec.size, png);
}

// ---- histogram ----------------------------------------------------------------------

void WriteHistogramPng(const fs::path& png, const HistogramSpec& spec) {
  RequireDisplay(png);
  CheckSize(png, spec.size);
  Range data;
  for (double v : spec.values) data.Add(v);
  if (data.Empty()) throw FigureError(png.string() + ": the histogram has no finite values");
  const double lo = spec.x.min.value_or(data.lo), hi = std::max(spec.x.max.value_or(data.hi), lo + 1e-12);
  const int bins = spec.bins > 0 ? spec.bins
                                 : std::clamp(int(std::sqrt(double(spec.values.size()))), 10, 60);
  const double width = (hi - lo) / bins;
  std::vector<double> centre(static_cast<std::size_t>(bins));
  std::vector<double> count(static_cast<std::size_t>(bins), 0.0);
  for (int b = 0; b < bins; ++b) centre[std::size_t(b)] = lo + (b + 0.5) * width;
  int outside = 0;
  for (double v : spec.values) {
    if (!std::isfinite(v) || v < lo || v > hi) {
      ++outside;
      continue;
    }
    count[std::size_t(std::min(bins - 1, int((v - lo) / width)))] += 1;
  }
  vtkNew<vtkChartXY> chart;
  StyleChart(chart, spec.title);
  chart->SetBarWidthFraction(0.95f);
  ApplyAxis(chart->GetAxis(vtkAxis::BOTTOM), spec.x, Range{lo, hi}, 0.02);
  auto* bars = vtkPlotBar::SafeDownCast(chart->AddPlot(vtkChart::BAR));
  bars->SetInputData(MakeTable({"x", spec.values_name.empty() ? "count" : spec.values_name}, {&centre, &count}),
                     0, 1);
  SetColor(bars, {120, 160, 210});
  bars->SetLabel(spec.values_name + (outside > 0 ? " (" + std::to_string(outside) + " outside the range)" : ""));
  Range ry{0, *std::max_element(count.begin(), count.end())};
  if (spec.expected_density) {
    std::vector<double> x, y;
    const double n = double(spec.values.size());
    for (int i = 0; i <= 200; ++i) {
      x.push_back(lo + (hi - lo) * i / 200);
      y.push_back(n * width * spec.expected_density(x.back()));
      ry.Add(y.back());
    }
    auto* curve = vtkPlotLine::SafeDownCast(chart->AddPlot(vtkChart::LINE));
    curve->SetInputData(MakeTable({"x", spec.expected_name.empty() ? "expected" : spec.expected_name}, {&x, &y}),
                        0, 1);
    curve->SetMarkerStyle(vtkPlotPoints::NONE);
    SetColor(curve, PaletteColor(1));
    curve->SetWidth(3);
    curve->SetLabel(spec.expected_name);
  }
  ApplyAxis(chart->GetAxis(vtkAxis::LEFT), Axis{spec.y_label, 0.0, std::nullopt, false}, ry, 0.08);
  RenderChart(chart, spec.size, png);
}

// ---- bar chart ----------------------------------------------------------------------

void WriteBarChartPng(const fs::path& png, const BarChartSpec& spec) {
  RequireDisplay(png);
  CheckSize(png, spec.size);
  if (spec.bars.empty()) throw FigureError(png.string() + ": the bar chart has no bars");
  Range rx{0, 0};
  for (const Bar& b : spec.bars) {
    if (!std::isfinite(b.value) || b.value < 0)
      throw FigureError(png.string() + ": bar \"" + b.label + "\" has no finite non-negative value");
    rx.Add(b.value);
  }
  vtkNew<vtkChartXY> chart;
  StyleChart(chart, spec.title);
  chart->SetShowLegend(false);
  ApplyAxis(chart->GetAxis(vtkAxis::BOTTOM), Axis{spec.value_label, 0.0, std::nullopt, false}, rx, 0.08);
  // Bar i at y = n - i (the first on top), as a thick segment from 0.
  const int n = int(spec.bars.size());
  vtkAxis* left = chart->GetAxis(vtkAxis::LEFT);
  ApplyAxis(left, Axis{"", 0.4, n + 0.6, false}, Range{0.4, n + 0.6}, 0);
  vtkNew<vtkDoubleArray> ticks;
  vtkNew<vtkStringArray> labels;
  const float width = float(std::clamp(0.55 * (spec.size.height - 140) / n, 4.0, 40.0));
  for (int i = 0; i < n; ++i) {
    const Bar& b = spec.bars[std::size_t(i)];
    const double y = n - i;
    ticks->InsertNextValue(y);
    std::ostringstream text;
    text << b.label << "  " << std::setprecision(3) << b.value << (spec.unit.empty() ? "" : " ") << spec.unit;
    labels->InsertNextValue(text.str());
    AddSegments(chart, {{{0, y}, {b.value, y}}}, b.color.value_or(PaletteColor(std::size_t(i))), width, "");
  }
  left->SetCustomTickPositions(ticks, labels);
  left->SetGridVisible(false);
  RenderChart(chart, spec.size, png);
}

// ---- vector field -------------------------------------------------------------------

namespace {

// The plotted extent of a vector field: its arrows' tails and the fixed
// axis limits.
std::pair<Range, Range> FieldExtent(const VectorFieldSpec& spec) {
  Range rx, ry;
  for (const ArrowGroup& g : spec.groups) {
    for (const Arrow& a : g.arrows) {
      rx.Add(a.at.x());
      ry.Add(a.at.y());
    }
  }
  for (const auto& [range, axis] : {std::pair{&rx, &spec.x}, {&ry, &spec.y}}) {
    if (axis->min) range->Add(*axis->min);
    if (axis->max) range->Add(*axis->max);
  }
  return {rx, ry};
}

}  // namespace

double AutoMagnification(const VectorFieldSpec& spec) {
  std::vector<double> lengths;
  for (const ArrowGroup& g : spec.groups)
    for (const Arrow& a : g.arrows) lengths.push_back(a.delta.norm());
  if (lengths.empty()) return 0;
  const auto [rx, ry] = FieldExtent(spec);
  const std::size_t k = lengths.size() * 95 / 100;
  std::nth_element(lengths.begin(), lengths.begin() + std::ptrdiff_t(k), lengths.end());
  const double p95 = std::max(lengths[k], 1e-12);
  const double width = std::max(rx.hi - rx.lo, 1e-9), height = std::max(ry.hi - ry.lo, 1e-9);
  // A long arrow as long as the mean spacing of the arrows (dense fields
  // stay readable), at most 5% of the diagonal.
  const double spacing = std::sqrt(width * height / double(lengths.size()));
  return RoundDownStep(std::min(0.05 * std::hypot(width, height), spacing) / p95);
}

double WriteVectorFieldPng(const fs::path& png, const VectorFieldSpec& spec) {
  RequireDisplay(png);
  CheckSize(png, spec.size);
  if (std::all_of(spec.groups.begin(), spec.groups.end(), [](const ArrowGroup& g) { return g.arrows.empty(); })) {
    throw FigureError(png.string() + ": the vector field has no arrows");
  }
  const double magnification = spec.magnification > 0 ? spec.magnification : AutoMagnification(spec);
  const auto [rx, ry] = FieldExtent(spec);
  vtkNew<vtkChartXY> chart;
  StyleChart(chart, spec.title + " (arrows magnified " + FormatLevel(magnification) + "x)");
  ApplyAxis(chart->GetAxis(vtkAxis::BOTTOM), spec.x, rx);
  ApplyAxis(chart->GetAxis(vtkAxis::LEFT), spec.y, ry);
  std::size_t colour = 0;
  for (const ArrowGroup& g : spec.groups) {
    std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segments;
    for (const Arrow& a : g.arrows) {
      const Eigen::Vector2d d = magnification * a.delta;
      const Eigen::Vector2d tip = a.at + d;
      segments.push_back({a.at, tip});
      // Arrow head: two barbs at +-26 degrees, 30% of the length.
      if (d.norm() > 0) {
        const Eigen::Vector2d back = -0.3 * d;
        for (double angle : {0.45, -0.45}) {
          segments.push_back({tip, tip + Eigen::Rotation2Dd(angle) * back});
        }
      }
    }
    AddSegments(chart, segments, g.color.value_or(PaletteColor(colour++)), 1.5f, g.name);
  }
  RenderChart(chart, spec.size, png);
  return magnification;
}

// ---- heat map and contours ---------------------------------------------------------

void WriteHeatMapPng(const fs::path& png, const HeatMapSpec& spec) {
  RequireDisplay(png);
  CheckSize(png, spec.size);
  CheckGrid(png, spec.grid);
  const Range r = GridRange(spec.grid);
  const double lo = spec.value_min.value_or(r.Empty() ? 0 : r.lo);
  const double hi = spec.value_max.value_or(r.Empty() ? 1 : r.hi);
  auto chart = HeatMapChart(spec.grid, spec.value_label, lo, hi, spec.grey);
  StyleMapChart(chart, spec.title, spec.x, spec.y, spec.grid);
  std::size_t colour = 1;
  for (const Polyline& p : spec.overlays) AddPolyline(chart, p, PaletteColor(colour++));
  RenderChart(chart, spec.size, png);
}

void WriteContourPng(const fs::path& png, const ContourSpec& spec) {
  RequireDisplay(png);
  CheckSize(png, spec.size);
  CheckGrid(png, spec.grid);
  const Grid& g = spec.grid;
  const Range data = GridRange(g);
  const Range r{spec.value_min.value_or(data.Empty() ? 0 : data.lo), spec.value_max.value_or(data.Empty() ? 1 : data.hi)};
  // Automatic levels only where there are values to contour.
  const Range shown{std::max(r.lo, data.Empty() ? r.lo : data.lo), std::min(r.hi, data.Empty() ? r.hi : data.hi)};
  const std::vector<double> levels = spec.levels.empty() ? AutoLevels(shown, 6) : spec.levels;
  vtkSmartPointer<vtkChartXY> chart;
  if (spec.fill) chart = HeatMapChart(g, spec.value_label, r.lo, r.hi, false);
  else chart = vtkSmartPointer<vtkChartXY>::New();
  StyleMapChart(chart, spec.title, spec.x, spec.y, g);
  // Contours of the values at the cell centres (point data).
  vtkNew<vtkImageData> samples;
  samples->SetDimensions(g.cols, g.rows, 1);
  const double dx = (g.x_max - g.x_min) / g.cols, dy = (g.y_max - g.y_min) / g.rows;
  samples->SetOrigin(g.x_min + dx / 2, g.y_min + dy / 2, 0);
  samples->SetSpacing(dx, dy, 1);
  samples->AllocateScalars(VTK_DOUBLE, 1);
  std::copy(g.values.begin(), g.values.end(), static_cast<double*>(samples->GetScalarPointer()));
  std::size_t colour = 0;
  for (double level : levels) {
    vtkNew<vtkContourFilter> contour;
    contour->SetInputData(samples);
    contour->SetValue(0, level);
    contour->Update();
    vtkPolyData* lines = contour->GetOutput();
    std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segments;
    vtkNew<vtkIdList> ids;
    for (vtkIdType c = 0; c < lines->GetNumberOfCells(); ++c) {
      lines->GetCellPoints(c, ids);
      for (vtkIdType k = 0; k + 1 < ids->GetNumberOfIds(); ++k) {
        double a[3], b[3];
        lines->GetPoint(ids->GetId(k), a);
        lines->GetPoint(ids->GetId(k + 1), b);
        segments.push_back({{a[0], a[1]}, {b[0], b[1]}});
      }
    }
    const Rgb line_colour = spec.fill ? Rgb{255, 255, 255} : PaletteColor(colour++);
    AddSegments(chart, segments, line_colour, 1.5f, spec.fill ? "" : spec.value_label + " = " + FormatLevel(level));
  }
  std::size_t overlay_colour = 1;
  for (const Polyline& p : spec.overlays) AddPolyline(chart, p, PaletteColor(overlay_colour++));
  if (spec.fill && !levels.empty()) {
    std::string note = "contours (white) at";
    for (double level : levels) note += " " + FormatLevel(level);
    chart->SetTitle(spec.title + "\n" + note);
  }
  RenderChart(chart, spec.size, png);
}

// ---- 3-D scene ----------------------------------------------------------------------

void WriteScenePng(const fs::path& png, const SceneSpec& spec) {
  RequireDisplay(png);
  CheckSize(png, spec.size);
  vtkNew<vtkRenderer> renderer;
  renderer->SetBackground(1, 1, 1);
  std::size_t colour = 0;
  std::vector<std::pair<std::string, Rgb>> legend;
  for (const SceneFrame& f : spec.frames) AddFrame(renderer, f);
  for (std::size_t i = 0; i < spec.rectangles.size(); ++i) {
    const SceneRectangle& r = spec.rectangles[i];
    AddRectangle(renderer, r, r.color.value_or(Tint(PaletteColor(i), 0.75)));
  }
  for (const ScenePoints& p : spec.points) {
    const Rgb c = p.color.value_or(PaletteColor(colour++));
    AddPoints(renderer, p, c);
    if (!p.name.empty()) legend.push_back({"o  " + p.name, c});
  }
  for (const SceneLines& l : spec.lines) {
    const Rgb c = l.color.value_or(PaletteColor(colour++));
    AddLines(renderer, l, c);
    if (!l.name.empty()) legend.push_back({"-  " + l.name, c});
  }
  for (const SceneEllipsoid& e : spec.ellipsoids) {
    const Rgb c = e.color.value_or(PaletteColor(colour++));
    AddEllipsoid(renderer, e, c);
    legend.push_back({"@  " + e.name + ": 1-sigma ellipsoid, magnified " + FormatLevel(e.magnification) + "x", c});
  }
  double bounds[6];
  renderer->ComputeVisiblePropBounds(bounds);
  if (!(bounds[1] >= bounds[0])) throw FigureError(png.string() + ": the scene is empty");
  vtkNew<vtkCubeAxesActor> box;
  box->SetBounds(bounds);
  box->SetCamera(renderer->GetActiveCamera());
  box->SetXTitle(("x (" + spec.units + ")").c_str());
  box->SetYTitle(("y (" + spec.units + ")").c_str());
  box->SetZTitle(("z (" + spec.units + ")").c_str());
  box->SetFlyModeToOuterEdges();
  box->SetGridLineLocation(vtkCubeAxesActor::VTK_GRID_LINES_FURTHEST);
  box->DrawXGridlinesOn();
  box->DrawYGridlinesOn();
  box->DrawZGridlinesOn();
  for (int i = 0; i < 3; ++i) {
    box->GetTitleTextProperty(i)->SetColor(0.1, 0.1, 0.1);
    box->GetTitleTextProperty(i)->SetFontSize(16);
    box->GetLabelTextProperty(i)->SetColor(0.25, 0.25, 0.25);
    box->GetLabelTextProperty(i)->SetFontSize(13);
  }
  for (vtkProperty* p : {box->GetXAxesLinesProperty(), box->GetYAxesLinesProperty(), box->GetZAxesLinesProperty(),
                         box->GetXAxesGridlinesProperty(), box->GetYAxesGridlinesProperty(),
                         box->GetZAxesGridlinesProperty()}) {
    p->SetColor(0.6, 0.6, 0.6);
  }
  renderer->AddActor(box);
  vtkCamera* camera = renderer->GetActiveCamera();
  const Eigen::Vector3d centre((bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2, (bounds[4] + bounds[5]) / 2);
  const Eigen::Vector3d eye = centre - spec.view_direction.normalized();
  camera->SetFocalPoint(centre.data());
  camera->SetPosition(eye.data());
  camera->SetViewUp(spec.view_up.data());
  camera->SetViewAngle(25);  // mild perspective: distances stay comparable
  renderer->ResetCamera(bounds);
  camera->Zoom(1.1);
  renderer->ResetCameraClippingRange();

  auto title = ScreenText(spec.title, 19, true, {25, 25, 25});
  title->GetTextProperty()->SetJustificationToCentered();
  title->GetTextProperty()->SetVerticalJustificationToTop();
  title->SetPosition(spec.size.width / 2.0, spec.size.height - 10.0);
  renderer->AddActor2D(title);
  for (std::size_t i = 0; i < legend.size(); ++i) {
    auto line = ScreenText(legend[i].first, 14, false, legend[i].second);
    line->SetPosition(12, 12 + 20.0 * double(legend.size() - 1 - i));
    renderer->AddActor2D(line);
  }
  vtkNew<vtkRenderWindow> window;
  window->SetOffScreenRendering(1);
  window->SetSize(spec.size.width, spec.size.height);
  window->SetMultiSamples(8);
  window->AddRenderer(renderer);
  WritePng(window, png);
}

}  // namespace calbench::report

namespace calbench::report {

PngSummary InspectPng(const fs::path& png) {
  vtkNew<vtkPNGReader> reader;
  if (!fs::is_regular_file(png) || !reader->CanReadFile(png.c_str())) {
    throw FigureError(png.string() + ": not a readable PNG file");
  }
  reader->SetFileName(png.c_str());
  reader->Update();
  vtkImageData* image = reader->GetOutput();
  int dims[3];
  image->GetDimensions(dims);
  const int channels = image->GetNumberOfScalarComponents();
  if (image->GetScalarType() != VTK_UNSIGNED_CHAR || channels < 1 || dims[0] < 1 || dims[1] < 1) {
    throw FigureError(png.string() + ": not an 8-bit image");
  }
  const auto* p = static_cast<const unsigned char*>(image->GetScalarPointer());
  const std::size_t n = std::size_t(dims[0]) * std::size_t(dims[1]);
  auto rgb = [&](std::size_t i) {
    const unsigned char* q = p + i * std::size_t(channels);
    return channels >= 3 ? (unsigned(q[0]) << 16) | (unsigned(q[1]) << 8) | q[2] : unsigned(q[0]) * 0x010101u;
  };
  std::set<unsigned> colours;
  double sum = 0, sum2 = 0;
  std::size_t differing = 0, coloured = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  const unsigned background = rgb(0);
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned c = rgb(i);
    const int r = int(c >> 16), g = int((c >> 8) & 255), b = int(c & 255);
    if (std::max({r, g, b}) - std::min({r, g, b}) > 60) {
      ++coloured;  // VTK's rows run bottom-up
      centroid += Eigen::Vector2d((double(i % std::size_t(dims[0])) + 0.5) / dims[0],
                                  1 - (double(i / std::size_t(dims[0])) + 0.5) / dims[1]);
    }
    colours.insert(c);
    const double grey = (double(c >> 16) + double((c >> 8) & 255) + double(c & 255)) / 3;
    sum += grey;
    sum2 += grey * grey;
    if (c != background) ++differing;
  }
  const double mean = sum / double(n);
  return {dims[0], dims[1], sum2 / double(n) - mean * mean, colours.size(), double(differing) / double(n),
          double(coloured) / double(n), coloured > 0 ? Eigen::Vector2d(centroid / double(coloured)) : centroid};
}

}  // namespace calbench::report
