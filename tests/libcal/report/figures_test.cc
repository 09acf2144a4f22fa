#include "libcal/report/figures.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tests/libcal/report/report_checks.h"

namespace fs = std::filesystem;
using namespace calbench::report;
using calbench::reporttest::ExpectDrawnFigure;

namespace {

fs::path OutDir() {
  const fs::path d = fs::path(CALBENCH_BINARY_DIR) / "report_test" / "figures";
  fs::create_directories(d);
  return d;
}

class FiguresTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { calbench::reporttest::TestDisplay(); }
};

Grid RadialGrid(int cols, int rows, double w, double h) {
  Grid g{cols, rows, 0, w, 0, h, {}};
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const double x = (c + 0.5) * w / cols - w / 2, y = (r + 0.5) * h / rows - h / 2;
      g.values.push_back(0.05 + 1e-6 * (x * x + y * y));
    }
  return g;
}

TEST_F(FiguresTest, PlotDrawsSeriesErrorBarsAndBandsWhereTheDataIs) {
  PlotSpec spec;
  spec.title = "Deviation per target";
  spec.x = {"target position (mm)"};
  spec.y = {"deviation (um)"};
  Series up{"mean, forward", {}, {}, {}};
  for (int i = 0; i <= 10; ++i) {
    up.x.push_back(20 * i);
    up.y.push_back(std::sin(i) * 3);
    up.y_error.push_back(2.0);
  }
  spec.series.push_back(up);
  spec.bands.push_back({"tolerance", -4, 4});
  const fs::path png = OutDir() / "plot.png";
  WritePlotPng(png, spec);
  const PngSummary s = ExpectDrawnFigure(png, 900, 620);
  // The band spans the whole width: coloured pixels centre horizontally.
  EXPECT_NEAR(s.coloured_centroid.x(), 0.5, 0.1);
}

TEST_F(FiguresTest, PointsLandOnTheirSideOfFixedAndReversedAxes) {
  PlotSpec spec;
  spec.title = "Placement";
  spec.x = {"u (px)", 0.0, 100.0};
  spec.y = {"v (px)", 0.0, 100.0, true};  // rows down, like an image
  Series s{"corners", {}, {}, {}, Mark::kPoints};
  for (int i = 0; i < 20; ++i) {
    s.x.push_back(85 + i * 0.5);  // right
    s.y.push_back(5 + i * 0.5);   // small v: the top of a reversed axis
  }
  s.width = 4;
  spec.series.push_back(s);
  const fs::path png = OutDir() / "placement.png";
  WritePlotPng(png, spec);
  const PngSummary p = ExpectDrawnFigure(png);
  EXPECT_GT(p.coloured_centroid.x(), 0.7);
  EXPECT_LT(p.coloured_centroid.y(), 0.35);
}

TEST_F(FiguresTest, HistogramWithExpectedDensity) {
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 0.3);
  HistogramSpec spec;
  spec.title = "Residuals";
  spec.x = {"residual (px)", -1.2, 1.2};
  spec.values_name = "x and y residuals";
  for (int i = 0; i < 2000; ++i) spec.values.push_back(noise(rng));
  spec.expected_name = "N(0, 0.3 px)";
  spec.expected_density = [](double x) { return std::exp(-x * x / (2 * 0.09)) / (0.3 * std::sqrt(2 * M_PI)); };
  const fs::path png = OutDir() / "histogram.png";
  WriteHistogramPng(png, spec);
  const PngSummary s = ExpectDrawnFigure(png);
  EXPECT_NEAR(s.coloured_centroid.x(), 0.5, 0.08);  // centred noise, centred bars
}

// The first bar is drawn on top: a long first bar and short others put the
// colour in the upper left.
TEST_F(FiguresTest, BarChartDrawsTheFirstBarOnTop) {
  BarChartSpec spec;
  spec.title = "Budget";
  spec.value_label = "RMS error (mm)";
  spec.unit = "mm";
  spec.bars = {{"a long source name that needs no legend", 1.0, Rgb{214, 39, 40}},
               {"b", 0.05, Rgb{214, 39, 40}},
               {"c", 0.05, Rgb{214, 39, 40}}};
  const fs::path png = OutDir() / "bars.png";
  WriteBarChartPng(png, spec);
  const PngSummary s = ExpectDrawnFigure(png);
  EXPECT_LT(s.coloured_centroid.y(), 0.45);
  EXPECT_GT(s.coloured_centroid.x(), 0.45);
  spec.bars.push_back({"negative", -1});
  EXPECT_THROW(WriteBarChartPng(OutDir() / "bad.png", spec), FigureError);
}

TEST_F(FiguresTest, VectorFieldStatesItsMagnification) {
  VectorFieldSpec spec;
  spec.title = "Residuals";
  spec.x = {"u (px)", 0.0, 640.0};
  spec.y = {"v (px)", 0.0, 480.0, true};
  ArrowGroup g{"view 1"};
  for (int u = 20; u < 640; u += 40)
    for (int v = 20; v < 480; v += 40) g.arrows.push_back({{u, v}, {0.1 * (u - 320) / 320, 0.1 * (v - 240) / 240}});
  spec.groups.push_back(g);
  const fs::path png = OutDir() / "vectors.png";
  const double m = WriteVectorFieldPng(png, spec);
  // 95th percentile arrow ~0.12 px drawn at most as long as the arrows' 40 px
  // spacing (= 5% of the 800 px diagonal), rounded down to 1-2-5: 200.
  EXPECT_EQ(m, 200);
  ExpectDrawnFigure(png);
  spec.magnification = 100;
  EXPECT_EQ(WriteVectorFieldPng(png, spec), 100);
}

TEST_F(FiguresTest, HeatMapAndContoursOverAnImageGrid) {
  HeatMapSpec heat;
  heat.title = "Coverage";
  heat.x = {"u (px)"};
  heat.y = {"v (px)", std::nullopt, std::nullopt, true};
  heat.grid = RadialGrid(32, 24, 640, 480);
  heat.value_label = "corners per cell";
  heat.overlays.push_back({"a box", {{100, 100}, {540, 100}, {540, 380}, {100, 380}}, true});
  const fs::path png = OutDir() / "heat.png";
  WriteHeatMapPng(png, heat);
  ExpectDrawnFigure(png);

  ContourSpec contour;
  contour.title = "Uncertainty";
  contour.x = heat.x;
  contour.y = heat.y;
  contour.grid = heat.grid;
  contour.value_label = "sigma (px)";
  contour.overlays = heat.overlays;
  for (bool fill : {true, false}) {
    contour.fill = fill;
    const fs::path c = OutDir() / (fill ? "contour_filled.png" : "contour_lines.png");
    WriteContourPng(c, contour);
    ExpectDrawnFigure(c);
  }
}

TEST_F(FiguresTest, SceneWithFramesBoardsPointsLinesAndEllipsoid) {
  SceneSpec spec;
  spec.title = "Board poses";
  spec.frames.push_back({"camera", Eigen::Isometry3d::Identity(), 60});
  for (int i = 0; i < 4; ++i) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translate(Eigen::Vector3d(-100 + 40 * i, -60, 400 + 80 * i));
    pose.rotate(Eigen::AngleAxisd(0.3 * (i - 1.5), Eigen::Vector3d::UnitY()));
    spec.rectangles.push_back({"view " + std::to_string(i), pose, 200, 125});
  }
  spec.points.push_back({"targets", {{0, 0, 300}, {50, 20, 500}}});
  spec.lines.push_back({"rays", {{{0, 0, 0}, {0, 0, 300}}, {{0, 0, 0}, {50, 20, 500}}}});
  Eigen::Matrix3d cov = Eigen::Vector3d(4, 1, 9).asDiagonal();
  spec.ellipsoids.push_back({"tip", {0, 0, 300}, cov, 5});
  const fs::path png = OutDir() / "scene.png";
  WriteScenePng(png, spec);
  ExpectDrawnFigure(png);
}

TEST_F(FiguresTest, BadSpecsAreRefusedNamingTheFile) {
  PlotSpec empty;
  EXPECT_THROW(WritePlotPng(OutDir() / "empty.png", empty), FigureError);
  PlotSpec mismatched;
  mismatched.series.push_back({"s", {1, 2}, {1}});
  try {
    WritePlotPng(OutDir() / "mismatch.png", mismatched);
    ADD_FAILURE() << "a series with 2 x and 1 y was drawn";
  } catch (const FigureError& e) {
    EXPECT_NE(std::string(e.what()).find("mismatch.png"), std::string::npos) << e.what();
  }
  HeatMapSpec heat;
  heat.grid = {2, 2, 0, 1, 0, 1, {1, 2, 3}};
  EXPECT_THROW(WriteHeatMapPng(OutDir() / "badgrid.png", heat), FigureError);
  EXPECT_THROW(InspectPng(OutDir() / "never-written.png"), FigureError);
}

TEST(FiguresWithoutDisplay, RefuseClearlyInsteadOfAborting) {
  // Run before the display exists? Not guaranteed in one binary: unset it.
  const char* had = std::getenv("DISPLAY");
  const std::string saved = had ? had : "";
  ::unsetenv("DISPLAY");
  PlotSpec spec;
  spec.series.push_back({"s", {1, 2}, {1, 2}});
  try {
    WritePlotPng(OutDir() / "nodisplay.png", spec);
    ADD_FAILURE() << "rendered without a display";
  } catch (const FigureError& e) {
    EXPECT_NE(std::string(e.what()).find("no X display"), std::string::npos) << e.what();
  }
  if (had) ::setenv("DISPLAY", saved.c_str(), 1);
}

}  // namespace
