// cal-marker: passive echogenic markers (Stoll, Ren, Dupont, IEEE TMI 2012;
// issue 12): design analysis, the theta/t solve and the marker shape
// calibration.
//
//   cal-marker analyze SHAPE [--h 10] [--s 2] [--q 0.71] [--p P] [--d D] [--e E]
//                      [--omega-theta 1] [--omega-t 1] [--curves DIR] [--report DIR] [--force]
//   cal-marker solve (--shape SHAPE | --calibration DOC --location x,z,phi [--method 1|2])
//                    [--q 0.71] (l1 l2 ... | --input CSV [-o CSV]) [--force]
//   cal-marker calibrate (--recording FILE | --volumes DIR | --bench BENCH --run-dir DIR [--keep-volumes])
//                        [--shape SHAPE]
//                        -o marker-shape.json [--method 1|2] [--mm-per-radian 40] [--max-order 8]
//                        [--report DIR] [--force]
//
// SHAPE is a fixture id (fixtures/markers/<id>.json) or a marker-shape JSON
// file. Lengths are mm; the pitch phi of --location is in degrees, theta is
// printed in radians (and degrees). Outputs are checked before the work and
// written atomically; an existing file is replaced only with --force (kept
// as .bak-<UTC time>), a report folder likewise (kept as DIR.bak-<UTC>).
//
// Exit status: 0 done; 1 bad input (unreadable or corrupt file, unknown
// fixture id, a shape that breaks uniqueness, measurements that do not fit
// the shape, a recording the calibration refuses), nothing written; 2 usage
// error; 3 the outputs are written but the report folder could not be;
// 4 (analyze) the analysis is written and the shape breaks a design
// constraint at the given limits.
#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "apps/cal-intrinsics/outputs.h"
#include "apps/cal-marker/analyze.h"
#include "apps/cal-marker/app_common.h"
#include "apps/cal-marker/calibrate.h"
#include "apps/cal-marker/solve.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/provenance.h"
#include "libcal/marker/shape_calibration_document.h"

namespace {

using namespace calbench;
using namespace calbench::markerapp;
namespace fs = std::filesystem;

const fs::path kFixtures = CALBENCH_FIXTURES_DIR;

struct AnalyzeArgs {
  std::string shape, curves;
  AnalyzeOptions options;
  double p = 0, d = 0, e = 0;
};

struct SolveArgs {
  std::string shape, calibration, location, input, output;
  int method = 1;
  double q = 0.71;
  std::vector<double> l;
};

int Analyze(AnalyzeArgs a, const CommonOptions& c) {
  const fs::path curves(a.curves);
  const std::string factors_csv = a.curves.empty() ? "" : (curves / "error_factors.csv").string();
  const std::string bound_csv = a.curves.empty() ? "" : (curves / "eps_theta_bound.csv").string();
  if (!a.curves.empty()) {
    std::error_code ec;
    if (!fs::exists(curves) && fs::is_directory(curves.parent_path().empty() ? "." : curves.parent_path()))
      fs::create_directory(curves, ec);
    app::CheckOutputFile("--curves", factors_csv, c.force);
    app::CheckOutputFile("--curves", bound_csv, c.force);
  }
  auto display = PrepareReport(c);
  const MarkerShape shape = LoadShapeArgument(a.shape, kFixtures);
  Say("analysing " + shape.name() + " (" + std::to_string(shape.ridges()) + " ridges)");
  const ShapeAnalysis analysis = AnalyseShape(shape, a.options);
  for (const std::string& line : AnalysisLines(shape, a.options, analysis)) Say(line);
  if (!a.curves.empty())
    SayWritten(CommitAll({{factors_csv, ErrorFactorCsv(analysis.curve)},
                          {bound_csv, BoundCsv(a.options.limits.s, a.options.limits.q)}},
                         {.force = c.force}));
  if (display && !WriteReportFolder(AnalysisReport(shape, a.options, analysis), c, "the analysis is printed"))
    return 3;
  if (!analysis.constraints.AllSatisfied()) {
    Say("the shape breaks a design constraint at these limits (see VIOLATED above)");
    return 4;
  }
  return 0;
}

int Solve(const SolveArgs& a, const CommonOptions& c) {
  if (!a.output.empty()) app::CheckOutputFile("-o", a.output, c.force);
  std::optional<ShapeCalibration> calibration;
  std::optional<MarkerSolver> solver;
  if (!a.calibration.empty()) {
    const MarkerLocation where = ParseLocation(a.location);
    calibration.emplace(ShapeCalibrationFromDocument(ReadDocument(a.calibration), a.calibration));
    Say("calibration " + a.calibration + ": " + calibration->nominal().name() + ", " +
        std::to_string(calibration->corrections().size()) + " locations; corrected at x " + Num(where.x, 2) +
        " mm, z " + Num(where.z, 2) + " mm, phi " + Num(where.phi * 180 / 3.14159265358979323846, 2) +
        " deg by method " + std::to_string(a.method));
    solver.emplace(*calibration, where, CorrectionMethod(a.method));
  } else {
    solver.emplace(LoadShapeArgument(a.shape, kFixtures));
  }
  const int n = solver->ridges();
  std::vector<Eigen::VectorXd> measurements;
  if (!a.input.empty()) {
    measurements = ReadMeasurementCsv(a.input, n);
  } else {
    if (int(a.l.size()) != n)
      throw MeasurementError("ridge positions: " + std::to_string(a.l.size()) + " given, but " + solver->shape().name() +
                             " has " + std::to_string(n) + " ridges (one position in mm per ridge)");
    measurements.push_back(Eigen::Map<const Eigen::VectorXd>(a.l.data(), n));
  }
  if (a.input.empty()) {
    Say(SolutionLine(solver->Solve(measurements.front()), a.q));
    return 0;
  }
  std::string csv = SolutionCsvHeader() + "\n";
  int ambiguous = 0;
  for (const Eigen::VectorXd& l : measurements) {
    const PoseSolution s = solver->Solve(l);
    ambiguous += s.Ambiguous(a.q) ? 1 : 0;
    csv += SolutionCsvRow(s, a.q) + "\n";
  }
  if (a.output.empty()) Say(csv.substr(0, csv.size() - 1));  // without its last newline: Say ends the line
  else SayWritten(CommitAll({{a.output, csv}}, {.force = c.force}));
  Say(std::to_string(measurements.size()) + " measurements from " + a.input + ", " + std::to_string(ambiguous) +
      " ambiguous (residual gap below q = " + Num(a.q, 3) + " mm)");
  return 0;
}

void AddCommon(CLI::App* sub, CommonOptions& c, bool report) {
  if (report) sub->add_option("--report", c.report, "also write a report folder (absent or empty; replaced only with --force)");
  sub->add_flag("--force", c.force, "replace existing outputs (the old ones are kept as .bak-<UTC time>)");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"passive echogenic markers: design analysis, theta/t solve, shape calibration"};
  app.require_subcommand(1);
  CommonOptions common;
  common.command_line = calbench::CommandLine(argc, argv);
  if (const char* user = std::getenv("USER")) common.operator_name = user;

  AnalyzeArgs an;
  CLI::App* analyze = app.add_subcommand("analyze", "design analysis of a marker shape (constraints, error factors, bound)");
  analyze->add_option("shape", an.shape, "fixture id (fixtures/markers) or marker-shape JSON file")->required();
  analyze->add_option("--h", an.options.limits.h, "marker length limit h (mm), constraint 1; the bound's h")
      ->capture_default_str()->check(CLI::PositiveNumber);
  analyze->add_option("--s", an.options.limits.s, "minimum ridge spacing s (mm), constraint 2")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  an.options.limits.q = 0.71;
  analyze->add_option("--q", an.options.limits.q, "path separation q (mm), constraint 4 and the bound")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  auto* p = analyze->add_option("--p", an.p, "curvature limit p (mm/rad^2), constraint 5")->check(CLI::PositiveNumber);
  auto* d = analyze->add_option("--d", an.d, "slope limit d (mm/rad), constraint 6")->check(CLI::PositiveNumber);
  auto* e = analyze->add_option("--e", an.e, "minimum angle between discontinuities e (rad), constraint 7")
                ->check(CLI::PositiveNumber);
  analyze->add_option("--omega-theta", an.options.omega_theta, "weight of eps_theta in the cost J (eq. 22)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  analyze->add_option("--omega-t", an.options.omega_t, "weight of eps_t in the cost J (eq. 22)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  analyze->add_option("--curves", an.curves, "write error_factors.csv and eps_theta_bound.csv into this folder");
  AddCommon(analyze, common, true);

  SolveArgs so;
  CLI::App* solve = app.add_subcommand("solve", "theta and t from measured ridge positions (eqs. 9-10)");
  auto* shape = solve->add_option("--shape", so.shape, "fixture id or marker-shape JSON file (the nominal shape)");
  auto* cal = solve->add_option("--calibration", so.calibration, "a marker-shape calibration document")->excludes(shape);
  solve->add_option("--location", so.location, "with --calibration: x,z,phi (mm, mm, degrees) to correct at")->needs(cal);
  solve->add_option("--method", so.method, "with --calibration: 1 the corrected shape, 2 the error curves")
      ->needs(cal)->capture_default_str()->check(CLI::IsMember({1, 2}));
  solve->add_option("--q", so.q, "ambiguity threshold: a second minimum within q (mm) flags the solve")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  auto* input = solve->add_option("--input", so.input, "CSV file of measurements, one row of n ridge positions (mm) a line");
  solve->add_option("-o,--output", so.output, "with --input: write the solutions as CSV here (else to stdout)")->needs(input);
  solve->add_option("l", so.l, "the n ridge positions (mm)")->excludes(input);
  AddCommon(solve, common, false);

  CalibrateArgs ca;
  CLI::App* calibrate = AddCalibrateCommand(app, ca);
  AddCommon(calibrate, common, true);
  calibrate->add_option("--operator", common.operator_name, "operator name (default $USER)");

  try {
    app.parse(argc, argv);
    if (*solve) {
      if (so.shape.empty() && so.calibration.empty()) throw CLI::RequiredError("--shape or --calibration");
      if (!so.calibration.empty() && so.location.empty()) throw CLI::RequiredError("--location (with --calibration)");
      if (so.input.empty() && so.l.empty()) throw CLI::RequiredError("the ridge positions l1 l2 ... or --input");
    }
    if (*calibrate) CheckCalibrateArgs(ca);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }
  if (*p) an.options.limits.p = an.p;
  if (*d) an.options.limits.d = an.d;
  if (*e) an.options.limits.e = an.e;
  return app::RunReportingErrors("cal-marker", [&] {
    // Ctrl-C: calibrate's long work has no stop point yet (calibrate.cc), so
    // Ctrl-C ends cal-marker at once, as it always has, rather than being
    // held until the end (outputs are written atomically: nothing half done).
    std::signal(SIGINT, SIG_DFL);
    if (*analyze) return Analyze(an, common);
    if (*solve) return Solve(so, common);
    return RunCalibrate(ca, common, kFixtures);
  });
}
