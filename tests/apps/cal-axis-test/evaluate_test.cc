// cal-axis-test --evaluate end to end: an interferometer export in, an
// axis-test calibration document out with the exact ISO 230-2 figures; a
// bad file refused with its name, line and what to do, and no report.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "apps/cal-axis-test/report_page.h"
#include "libcal/accuracy/measurement_file.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/sha256.h"
#include "tests/apps/cal-intrinsics/run_app.h"
#include "tests/libcal/report/report_checks.h"

namespace calbench {
namespace {

using apptest::FreshDir;
using apptest::Slurp;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

struct Result {
  int status = -1;
  std::string output;
};

Result RunAxisTest(const std::string& args, const fs::path& dir) {
  const fs::path log = dir / "log.txt";
  const std::string cmd = std::string(CALBENCH_BINARY_DIR "/apps/cal-axis-test/cal-axis-test ") + args +
                          " > " + log.string() + " 2>&1";
  const int raw = std::system(cmd.c_str());
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, Slurp(log)};
}

// The hand-computed set of tests/libcal/accuracy/iso230_2_test.cc as an
// XL-80-style export: deviations in um, targets 0..100 mm, 5 runs.
// Its figures (um): A 13, A_up 12, A_down 11, R 12, B 6, B_mean 1.4, E 9, M 5.5.
std::string HandExport(const std::string& nan_at_run_3 = "") {
  const double up[5][5] = {
      {3, 1, 2, 1, 3}, {4, 4, 4, 4, 4}, {2, -4, -1, 2, -4}, {2, 0, 1, 0, 2}, {-2, 2, 0, -2, 2}};
  const double down[5][5] = {
      {1, -3, -1, -3, 1}, {4, 2, 3, 2, 4}, {0, 1, -1, 1, -1}, {-5, -5, -5, -5, -5}, {4, 0, 2, 4, 0}};
  std::ostringstream s;
  s << "Linear measurement export\nMachine;bench stage\nAxis;X\nUnits: position=mm deviation=um\n\n"
       "Run;Target position;Direction;Error\n";
  for (int j = 0; j < 5; ++j) {
    for (int i = 0; i < 5; ++i) s << j + 1 << ";" << 25 * i << ";forward;" << up[i][j] << "\n";
    for (int i = 4; i >= 0; --i)
      s << j + 1 << ";" << 25 * i << ";backward;"
        << (j == 2 && i == 1 && !nan_at_run_3.empty() ? nan_at_run_3 : std::to_string(down[i][j]))
        << "\n";
  }
  return s.str();
}

double Figure(const CalibrationDocument& doc, const char* name) {
  return doc.results.at("figures").at(name).get<double>();
}

TEST(CalAxisTestEvaluate, ExportGivesAxisTestDocumentWithExactFigures) {
  const fs::path dir = FreshDir("cal_axis_test_evaluate", "export");
  std::ofstream(dir / "x.csv") << HandExport();
  const Result r =
      RunAxisTest("--evaluate " + (dir / "x.csv").string() + " -o " + (dir / "x.json").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output,
              HasSubstr("5 targets x 5 runs, both directions (positions in mm, deviations in um)"));
  EXPECT_THAT(r.output, HasSubstr("A  =    13.00"));
  const CalibrationDocument doc = ReadDocument(dir / "x.json");  // schema-valid
  EXPECT_EQ(doc.kind, DocumentKind::kAxisTest);
  ASSERT_EQ(doc.frames.size(), 1u);
  EXPECT_EQ(doc.frames[0].name, "axis");
  EXPECT_EQ(doc.results.at("axis"), "X");
  // Figures in mm, exact to rounding (the inputs are integers of um).
  const double tol = 1e-15;
  EXPECT_NEAR(Figure(doc, "A"), 13e-3, tol);
  EXPECT_NEAR(Figure(doc, "A_up"), 12e-3, tol);
  EXPECT_NEAR(Figure(doc, "A_down"), 11e-3, tol);
  EXPECT_NEAR(Figure(doc, "R"), 12e-3, tol);
  EXPECT_NEAR(Figure(doc, "B"), 6e-3, tol);
  EXPECT_NEAR(Figure(doc, "B_mean"), 1.4e-3, tol);
  EXPECT_NEAR(Figure(doc, "E"), 9e-3, tol);
  EXPECT_NEAR(Figure(doc, "M"), 5.5e-3, tol);
  const auto& t3 = doc.results.at("figures").at("targets").at(3);  // 75 mm: B_i = 6, R_i = 8
  EXPECT_DOUBLE_EQ(t3.at("target").get<double>(), 75);
  EXPECT_NEAR(t3.at("reversal_B").get<double>(), 6e-3, tol);
  EXPECT_NEAR(t3.at("repeatability_R").get<double>(), 8e-3, tol);
  EXPECT_NEAR(t3.at("mean_down").get<double>(), -5e-3, tol);
  // Residuals: the 50 deviations; provenance: the export, hashed.
  ASSERT_EQ(doc.residuals.size(), 2u);
  EXPECT_EQ(doc.residuals[0].count, 50);
  EXPECT_NEAR(doc.residuals[0].max, 5e-3, tol);
  ASSERT_EQ(doc.provenance.inputs.size(), 1u);
  EXPECT_EQ(doc.provenance.inputs[0].sha256, Sha256File(dir / "x.csv"));
  EXPECT_EQ(doc.provenance.tool, "cal-axis-test");
  EXPECT_EQ(doc.results.at("measurement").at("deviation_unit"), "um");
  EXPECT_EQ(doc.results.at("measurement").at("meets_iso230_2_minimum"), true);

  // The JSON form of the same measurements gives the same figures.
  nlohmann::json j = {{"axis", "X"}, {"units", {{"position", "mm"}, {"deviation", "mm"}}}};
  for (const auto& t : doc.results.at("deviations"))
    for (const char* dir_name : {"up", "down"})
      for (size_t k = 0; k < t.at(dir_name).size(); ++k)
        j["measurements"].push_back({{"target", t.at("target")},
                                     {"run", k + 1},
                                     {"direction", dir_name},
                                     {"deviation", t.at(dir_name)[k]}});
  std::ofstream(dir / "x-in.json") << j.dump();
  ASSERT_EQ(RunAxisTest(
                "--evaluate " + (dir / "x-in.json").string() + " -o " + (dir / "y.json").string(), dir)
                .status,
            0);
  EXPECT_EQ(ReadDocument(dir / "y.json").results.at("figures"), doc.results.at("figures"));
}

TEST(CalAxisTestEvaluate, BadExportIsRefusedByLineAndWritesNothing) {
  const fs::path dir = FreshDir("cal_axis_test_evaluate", "bad");
  std::ofstream(dir / "nan.csv") << HandExport("nan");
  const std::string out = (dir / "r.json").string();
  Result r = RunAxisTest("--evaluate " + (dir / "nan.csv").string() + " -o " + out, dir);
  EXPECT_EQ(r.status, 1);
  // Header block of 6 lines; run 3 starts at line 27; its 25 mm down row is
  // the 9th of the run.
  EXPECT_THAT(
      r.output,
      HasSubstr((dir / "nan.csv").string() +
                ": line 35: deviation \"nan\" is not a finite number: correct or remove the line"));
  EXPECT_FALSE(fs::exists(out));
  r = RunAxisTest("--evaluate " + (dir / "absent.csv").string() + " -o " + out, dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("absent.csv: no such file"));
  EXPECT_FALSE(fs::exists(out));
  // A different --axis than the file names is refused as a usage error.
  std::ofstream(dir / "x.csv") << HandExport();
  r = RunAxisTest("--evaluate " + (dir / "x.csv").string() + " --axis Y -o " + out, dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("--axis Y differs from the axis X that"));
  EXPECT_FALSE(fs::exists(out));
  // --evaluate runs nothing: bench options are refused with it.
  EXPECT_EQ(
      RunAxisTest("--evaluate " + (dir / "x.csv").string() + " --bench sim-default -o " + out, dir)
          .status,
      2);
}

// Standard output closed under the program (`cal-axis-test ... | head -1`,
// the reader gone): exit 1 saying so, not a silent death by SIGPIPE, and the
// report, written after the printed figures, is not written.
TEST(CalAxisTestEvaluate, AClosedStandardOutputStopsTheWorkWithNothingWritten) {
  const fs::path dir = FreshDir("cal_axis_test_evaluate", "closed_stdout");
  std::ofstream(dir / "x.csv") << HandExport();
  const apptest::AppResult r =
      apptest::RunIntoClosedPipe(CALBENCH_BINARY_DIR "/apps/cal-axis-test/cal-axis-test",
                                 "--evaluate " + (dir / "x.csv").string() + " -o " + (dir / "x.json").string(), dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("cal-axis-test: standard output was closed"));
  EXPECT_THAT(r.output, HasSubstr("nothing written"));
  EXPECT_FALSE(fs::exists(dir / "x.json"));
}

TEST(CalAxisTestEvaluate, ExistingReportIsReplacedOnlyWithForceKeepingABackup) {
  const fs::path dir = FreshDir("cal_axis_test_evaluate", "force");
  std::ofstream(dir / "x.csv") << HandExport();
  const std::string args =
      "--evaluate " + (dir / "x.csv").string() + " -o " + (dir / "r.json").string();
  ASSERT_EQ(RunAxisTest(args, dir).status, 0);
  const std::string first = Slurp(dir / "r.json");
  const Result again = RunAxisTest(args, dir);
  EXPECT_EQ(again.status, 2);
  EXPECT_THAT(again.output, HasSubstr("r.json: exists; pass --force to replace it"));
  EXPECT_EQ(Slurp(dir / "r.json"), first);
  ASSERT_EQ(RunAxisTest(args + " --force", dir).status, 0);
  int backups = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().starts_with("r.json.bak-")) {
      ++backups;
      EXPECT_EQ(Slurp(e.path()), first);
    }
  EXPECT_EQ(backups, 1);
}

// The plot draws the figures it names: bands A, E and M as tall as the
// figures, B from x̄↓ to x̄↑ at the target where |B_i| is largest (75 mm in
// the hand data), R over the span it measures at its target (50 mm), the
// means with 2s bars.
TEST(CalAxisTestReport, DeviationPlotDrawsTheFigures) {
  const accuracy::AxisFigures f =
      accuracy::EvaluateIso230(accuracy::ParseIso230Csv(HandExport(), "x.csv").data);
  const report::PlotSpec p = AxisDeviationPlot(f, "X");
  ASSERT_EQ(p.bands.size(), 3u);
  const double tol = 1e-9;                                      // um
  EXPECT_NEAR(p.bands[0].y_high - p.bands[0].y_low, 13, tol);   // A
  EXPECT_NEAR(p.bands[0].y_low, -7, tol);                       // x̄↑ - 2s↑ at 50 mm
  EXPECT_NEAR(p.bands[1].y_high - p.bands[1].y_low, 9, tol);    // E
  EXPECT_NEAR(p.bands[2].y_high - p.bands[2].y_low, 5.5, tol);  // M
  ASSERT_EQ(p.series.size(), 4u);
  const double mean_up[] = {2, 4, -1, 1, 0}, two_s_down[] = {4, 2, 2, 0, 4};  // um
  ASSERT_EQ(p.series[0].y.size(), 5u);
  ASSERT_EQ(p.series[1].y_error.size(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_NEAR(p.series[0].y[i], mean_up[i], tol) << i;
    EXPECT_NEAR(p.series[1].y_error[i], two_s_down[i], tol) << i;
  }
  const report::Series& b = p.series[2];
  EXPECT_DOUBLE_EQ(b.x[0], 75);
  EXPECT_NEAR(b.y[1] - b.y[0], 6, tol);
  const report::Series& r = p.series[3];
  EXPECT_NEAR(r.x[0], 50, 2);    // drawn just beside its target
  EXPECT_NEAR(r.y[0], -7, tol);  // R = R↑ = 4s↑ there: x̄↑ ± 2s↑ = -1 ± 6
  EXPECT_NEAR(r.y[1], 5, tol);
}

TEST(CalAxisTestReport, ReportFolderHasTheDrawnPlotAndTheNumbers) {
  const fs::path dir = FreshDir("cal_axis_test_evaluate", "report");
  std::ofstream(dir / "x.csv") << HandExport();
  const std::string args = "--evaluate " + (dir / "x.csv").string() + " -o " +
                           (dir / "x.json").string() + " --report-dir " + (dir / "rep").string();
  const Result r = RunAxisTest(args, dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(reporttest::ExpectReportComplete(dir / "rep"), (std::set<std::string>{"deviations.png"}));
  const std::string html = Slurp(dir / "rep" / "index.html");
  EXPECT_THAT(html, HasSubstr("<td>A, accuracy</td><td>13.00</td><td>12.00</td><td>11.00</td>"));
  EXPECT_THAT(html, HasSubstr("<td>B, reversal error (max |B\u1d62|)</td><td>6.00</td>"));
  EXPECT_THAT(html, HasSubstr("<td>75</td><td>1.00</td><td>-5.00</td>"));  // the 75 mm row
  // A second run is refused before any work unless --force.
  std::filesystem::remove(dir / "x.json");
  const Result again = RunAxisTest(args, dir);
  EXPECT_EQ(again.status, 2);
  EXPECT_THAT(again.output, HasSubstr("--report-dir"));
  EXPECT_FALSE(fs::exists(dir / "x.json"));
}

}  // namespace
}  // namespace calbench
