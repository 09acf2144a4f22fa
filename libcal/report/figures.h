// Report figures: plain descriptions of what to draw, and one function per
// kind that renders it with VTK into a PNG file.
//
// VTK is used here and only here (figures.cc). Rendering is offscreen but
// Debian's VTK 9.1 is built for X11/GLX only, so an X display must be
// reachable through $DISPLAY: a tool gets one from rigs/display
// (RenderDisplay: the user's display, or a private Xvfb on a machine with
// none). libcal itself starts no process.
//
// Every figure states its title and its axes with units; a figure that
// magnifies something (residual arrows, an uncertainty ellipsoid) says so in
// its title or legend.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace calbench::report {

// A figure could not be drawn or written (no display, bad spec, disk);
// what() names the file.
class FigureError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Rgb {
  unsigned char r = 0, g = 0, b = 0;
};

struct Axis {
  std::string label;               // with units: "target position (mm)"
  std::optional<double> min, max;  // unset: fitted to the data
  bool reversed = false;           // increasing downwards / leftwards (image rows)
};

struct FigureSize {
  int width = 900;
  int height = 620;
};

// ---- line / scatter plot ----------------------------------------------------

enum class Mark { kLine, kPoints, kLineAndPoints };

struct Series {
  std::string name;  // legend entry
  std::vector<double> x, y;
  // Empty, or one half-width per point: a vertical bar from y - e to y + e.
  std::vector<double> y_error;
  Mark mark = Mark::kLineAndPoints;
  std::optional<Rgb> color;  // unset: the next palette colour
  float width = 2;           // line width and marker size (px)
};

// A shaded horizontal band across the plot, y_low..y_high, in the legend.
struct Band {
  std::string name;
  double y_low = 0, y_high = 0;
  std::optional<Rgb> color;
};

struct PlotSpec {
  std::string title;
  Axis x, y;
  std::vector<Series> series;
  std::vector<Band> bands;  // drawn beneath the series
  FigureSize size;
};

void WritePlotPng(const std::filesystem::path& png, const PlotSpec& spec);

// ---- histogram with an expected density -------------------------------------

struct HistogramSpec {
  std::string title;
  Axis x;                           // x.min/x.max: the binned range (else the data's)
  std::string y_label = "count";
  std::string values_name;          // legend entry for the bars
  std::vector<double> values;
  int bins = 0;                     // 0: about sqrt(count), 10..60
  // Optional probability density (per unit of x) of what the values should
  // follow; drawn as a curve scaled to counts (count x bin width).
  std::string expected_name;
  std::function<double(double)> expected_density;
  FigureSize size;
};

void WriteHistogramPng(const std::filesystem::path& png, const HistogramSpec& spec);

// ---- horizontal bar chart (one bar per named quantity) -----------------------

struct Bar {
  std::string label;  // drawn beside the bar with its value: "tracker 0.313 mm"
  double value = 0;   // >= 0
  std::optional<Rgb> color;
};

struct BarChartSpec {
  std::string title;
  std::string value_label;  // the values' axis, with units: "RMS error (mm)"
  std::string unit;         // appended to each bar's value in its label ("mm")
  std::vector<Bar> bars;    // drawn top to bottom in this order
  FigureSize size;
};

// Category labels sit on the left axis, so long names need no legend.
void WriteBarChartPng(const std::filesystem::path& png, const BarChartSpec& spec);

// ---- 2-D vector field (residual quivers) ------------------------------------

struct Arrow {
  Eigen::Vector2d at;     // tail
  Eigen::Vector2d delta;  // in the same units as at, before magnification
};

struct ArrowGroup {
  std::string name;  // legend entry
  std::vector<Arrow> arrows;
  std::optional<Rgb> color;
};

struct VectorFieldSpec {
  std::string title;
  Axis x, y;  // for an image: x 0..width, y 0..height reversed (rows down)
  std::vector<ArrowGroup> groups;
  // Drawn length = magnification x |delta|. 0: chosen so the 95th-percentile
  // arrow is as long as the arrows' mean spacing (at most 5% of the plot's
  // diagonal), rounded down to 1, 2 or 5 x 10^k. The title says the
  // magnification either way.
  double magnification = 0;
  FigureSize size;
};

// Returns the magnification used.
double WriteVectorFieldPng(const std::filesystem::path& png, const VectorFieldSpec& spec);

// The magnification WriteVectorFieldPng would choose for spec (0 without
// arrows): to give several fields one common scale.
double AutoMagnification(const VectorFieldSpec& spec);

// ---- gridded maps: heat map and contours --------------------------------------

// Values at the centres of cols x rows cells tiling [x_min, x_max] x
// [y_min, y_max]; row-major, row 0 at y_min. NaN: no value (drawn blank).
struct Grid {
  int cols = 0, rows = 0;
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;
  std::vector<double> values;

  double& at(int col, int row) { return values[std::size_t(row) * std::size_t(cols) + std::size_t(col)]; }
  double at(int col, int row) const { return values[std::size_t(row) * std::size_t(cols) + std::size_t(col)]; }
};

struct Polyline {
  std::string name;  // legend entry
  std::vector<Eigen::Vector2d> points;
  bool closed = false;
  std::optional<Rgb> color;
  float width = 2.5f;
};

struct HeatMapSpec {
  std::string title;
  Axis x, y;
  Grid grid;
  std::string value_label;                    // colour bar title, with units
  std::optional<double> value_min, value_max;  // unset: the data's range
  // Grey levels instead of viridis: for an image (B-mode, camera frame)
  // with coloured overlays on it.
  bool grey = false;
  std::vector<Polyline> overlays;
  FigureSize size;
};

void WriteHeatMapPng(const std::filesystem::path& png, const HeatMapSpec& spec);

struct ContourSpec {
  std::string title;
  Axis x, y;
  Grid grid;
  std::string value_label;     // legend prefix and colour bar title, with units
  std::vector<double> levels;  // empty: about 7 round levels over the colour range
  bool fill = true;            // the grid as a heat map beneath the contours
  // Colour range (and the automatic levels' range); unset: the data's.
  // Cap it where a few cells (an imager's corners) would wash out the rest.
  std::optional<double> value_min, value_max;
  std::vector<Polyline> overlays;  // e.g. the valid-intrinsics region
  FigureSize size;
};

void WriteContourPng(const std::filesystem::path& png, const ContourSpec& spec);

// ---- 3-D scene -------------------------------------------------------------------

// A coordinate frame drawn as an x/y/z triad (red/green/blue) with its name.
struct SceneFrame {
  std::string name;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // T_scene_frame
  double axis_length = 50;
};

// A planar rectangle spanning [0, width] x [0, height] of its own x-y plane
// (a calibration board: origin at a corner), placed by pose.
struct SceneRectangle {
  std::string name;  // drawn at its centre; may be empty
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // T_scene_rectangle
  double width = 0, height = 0;
  std::optional<Rgb> color;  // unset: a pale palette colour per rectangle
  double opacity = 0.6;
};

struct ScenePoints {
  std::string name;
  std::vector<Eigen::Vector3d> points;
  std::optional<Rgb> color;
  float size = 6;  // px
};

struct SceneLines {
  std::string name;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> segments;
  std::optional<Rgb> color;
  float width = 2;
};

// The 1-sigma ellipsoid of a 3x3 covariance (scene units squared), drawn
// magnified about its centre; the legend states the magnification.
struct SceneEllipsoid {
  std::string name;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  double magnification = 1;
  std::optional<Rgb> color;
};

struct SceneSpec {
  std::string title;
  std::string units = "mm";  // the axes' labels: "x (mm)"
  std::vector<SceneFrame> frames;
  std::vector<SceneRectangle> rectangles;
  std::vector<ScenePoints> points;
  std::vector<SceneLines> lines;
  std::vector<SceneEllipsoid> ellipsoids;
  // Viewing direction (from the eye towards the scene) and up, in scene
  // coordinates. The default suits a camera frame (z forward, y down): from
  // the left, above and a little behind the camera.
  Eigen::Vector3d view_direction{1.0, 0.55, 0.6};
  Eigen::Vector3d view_up{0, -1, 0};
  FigureSize size;
};

void WriteScenePng(const std::filesystem::path& png, const SceneSpec& spec);

// ---- checking a written figure ----------------------------------------------------

// What a PNG holds, to tell a drawn figure from a blank one (tests, and
// a tool that checks its own report).
struct PngSummary {
  int width = 0, height = 0;
  double grey_variance = 0;    // of 0..255 grey levels over all pixels
  std::size_t colours = 0;     // distinct RGB values
  double non_background = 0;   // share of pixels differing from the corner pixel
  // Share of clearly coloured pixels (max - min channel > 60): data drawn
  // in the palette, not the grey of text and axes; and their centroid as a
  // fraction of width (from the left) and height (from the top).
  double coloured = 0;
  Eigen::Vector2d coloured_centroid = Eigen::Vector2d::Zero();
};

// Throws FigureError when png cannot be read as a PNG.
PngSummary InspectPng(const std::filesystem::path& png);

}  // namespace calbench::report
