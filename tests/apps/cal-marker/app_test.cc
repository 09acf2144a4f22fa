// cal-marker end to end, run as a process: analyze's numbers against the
// library and the paper, solve's round trip against the truth, calibrate on
// a small simulated ridge recording (the document loads back and corrects
// as the library's fit of the same recording), the report pages drawn, and
// each bad input refused by name with nothing written.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "libcal/io/calibration_document.h"
#include "libcal/io/provenance.h"
#include "libcal/marker/design_analysis.h"
#include "libcal/marker/pose_solve.h"
#include "libcal/marker/ridge_recording.h"
#include "libcal/marker/shape_calibration.h"
#include "libcal/marker/shape_calibration_document.h"
#include "libcal/marker/volume_recording.h"
#include "rigs/protocol/marker_protocol.h"
#include "tests/apps/cal-intrinsics/run_app.h"
#include "tests/libcal/report/report_checks.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
using apptest::AppResult;
using apptest::FreshDir;
using apptest::Slurp;
using ::testing::HasSubstr;

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180;
const std::string kApp = CALBENCH_BINARY_DIR "/apps/cal-marker/cal-marker";

AppResult RunMarker(const std::string& args, const fs::path& dir) { return apptest::RunProgram(kApp, args, dir); }

MarkerShape Fixture(const std::string& id) {
  return ReadMarkerShapeFile(std::string(CALBENCH_FIXTURES_DIR) + "/markers/" + id + ".json");
}

// Rows of a CSV file (header skipped) as numbers.
std::vector<std::vector<double>> ReadCsv(const fs::path& file) {
  std::vector<std::vector<double>> rows;
  std::stringstream in(Slurp(file));
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::stringstream fields(line);
    for (std::string f; std::getline(fields, f, ',');) row.push_back(std::stod(f));
    rows.push_back(row);
  }
  return rows;
}

// ---- analyze -------------------------------------------------------------------------

TEST(CalMarkerAnalyze, ErrorFactorsOfExamples1And2AsPublishedAndAsTheLibrary) {
  // The paper's values (Section III-C), which the fixtures reproduce within 3 %.
  struct Case {
    std::string id;
    double eps_t, eps_theta;
  };
  for (const Case& c : {Case{"stoll2012-example1", 1 / std::sqrt(2.0), 1.1}, Case{"stoll2012-example2", 1 / std::sqrt(3.0), 0.74}}) {
    const fs::path dir = FreshDir("cal-marker-test", "analyze-" + c.id);
    const AppResult r = RunMarker("analyze " + c.id + " --curves " + (dir / "curves").string(), dir);
    // Both satisfy every constraint at h = 10, s = 2 (Example 1: q does not apply to two ridges).
    ASSERT_EQ(r.status, 0) << r.output;
    const auto rows = ReadCsv(dir / "curves" / "error_factors.csv");
    ASSERT_EQ(rows.size(), 4096u);
    const ErrorFactorSummary lib = SummariseErrorFactors(SampleErrorFactors(Fixture(c.id)));
    double eps_t_max = 0, eps_theta_max = 0;
    for (const auto& row : rows) eps_t_max = std::max(eps_t_max, row[1]), eps_theta_max = std::max(eps_theta_max, row[2]);
    EXPECT_NEAR(eps_t_max, c.eps_t, 0.03 * c.eps_t) << c.id;
    EXPECT_NEAR(eps_theta_max, c.eps_theta, 0.03 * c.eps_theta) << c.id;
    // The CSV is written with 9 significant digits.
    EXPECT_NEAR(eps_theta_max, lib.eps_theta_max, 1e-8) << c.id;
    char printed[64];
    std::snprintf(printed, sizeof printed, "eps_theta: max %.4f", lib.eps_theta_max);
    EXPECT_THAT(r.output, HasSubstr(printed));
    EXPECT_THAT(r.output, HasSubstr("projected arc length Omega (eq. 26): "));
    // The bound at the analysed limits, n = 2..5, and the Fig. 16 curves.
    for (int n = 2; n <= 5; ++n) {
      std::snprintf(printed, sizeof printed, "n = %d: %.4f", n, EpsThetaLowerBound({n, 10, 2, 0.71, true}));
      EXPECT_THAT(r.output, HasSubstr(printed));
    }
    bool found = false;
    for (const auto& row : ReadCsv(dir / "curves" / "eps_theta_bound.csv")) {
      if (row[0] == 3 && row[1] == 10) {
        found = true;
        EXPECT_NEAR(row[2], EpsThetaLowerBound({3, 10, 2, 0.71, true}), 1e-8);
        EXPECT_NEAR(row[3], EpsThetaLowerBound({3, 10, 2, 0.71, false}), 1e-8);
      }
    }
    EXPECT_TRUE(found);
    // The curves are not replaced without --force; with it the old ones are kept.
    const std::string again = "analyze " + c.id + " --curves " + (dir / "curves").string();
    EXPECT_EQ(RunMarker(again, dir).status, 2);
    const AppResult forced = RunMarker(again + " --force", dir);
    EXPECT_EQ(forced.status, 0) << forced.output;
    EXPECT_THAT(forced.output, HasSubstr("(the previous file is kept as " + (dir / "curves").string() + "/error_factors.csv.bak-"));
  }
}

TEST(CalMarkerAnalyze, ReportsTheViolatedConstraintWithItsAnglesAndDrawsFigs7And16) {
  // Eq. (3)'s projected curve turns tighter than q/2 where f3' = 0: its
  // separation is 0.04 mm < q = 0.71 (README), so constraint 4 is violated.
  reporttest::TestDisplay();  // one display for the process and its children
  const fs::path dir = FreshDir("cal-marker-test", "analyze-eq3");
  const AppResult r = RunMarker("analyze stoll2012-eq3 --report " + (dir / "report").string(), dir);
  EXPECT_EQ(r.status, 4) << r.output;
  const ConstraintReport lib = CheckConstraints(Fixture("stoll2012-eq3"), {10, 2, 0.71, {}, {}, {}});
  const ConstraintResult& sep = lib.Get(4);
  char printed[128];
  std::snprintf(printed, sizeof printed, "4. separation q (eq. 12): VIOLATED, value %.4f (limit 0.7100), at theta %.4f",
                sep.value, sep.theta);
  EXPECT_THAT(r.output, HasSubstr(printed));
  const std::set<std::string> pngs = reporttest::ExpectReportComplete(dir / "report");
  EXPECT_EQ(pngs, (std::set<std::string>{"error_factors.png", "eps_theta_bound.png"}));
}

TEST(CalMarkerAnalyze, UnknownIdAndCorruptFileAreNamed) {
  const fs::path dir = FreshDir("cal-marker-test", "analyze-bad");
  AppResult r = RunMarker("analyze stoll2012-example9", dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("'stoll2012-example9': not a fixture id"));
  EXPECT_THAT(r.output, HasSubstr("stoll2012-example2"));  // the ids there are
  std::ofstream(dir / "cut.json") << Slurp(std::string(CALBENCH_FIXTURES_DIR) + "/markers/stoll2012-example2.json").substr(0, 200);
  r = RunMarker("analyze " + (dir / "cut.json").string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr((dir / "cut.json").string()));
  r = RunMarker("analyze " + (dir / "absent.json").string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("absent.json"));
}

// ---- solve ---------------------------------------------------------------------------

TEST(CalMarkerSolve, RoundTripsRandomPosesOfContinuousAndDiscontinuousShapes) {
  for (const std::string id : {"stoll2012-example2", "stoll2012-example3"}) {
    const fs::path dir = FreshDir("cal-marker-test", "solve-" + id);
    const MarkerShape shape = Fixture(id);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> theta(0, 2 * kPi), t(-20, 20);
    std::vector<std::pair<double, double>> truth;
    std::ofstream csv(dir / "l.csv");
    csv << "# ridge positions, mm\nl1,l2,l3\n";
    for (int k = 0; k < 50; ++k) {
      truth.emplace_back(theta(rng), t(rng));
      const Eigen::VectorXd l = shape.Value(truth.back().first).array() + truth.back().second;
      char row[128];
      std::snprintf(row, sizeof row, "%.17g,%.17g,%.17g\n", l(0), l(1), l(2));
      csv << row;
    }
    csv.close();
    const AppResult r = RunMarker("solve --shape " + id + " --input " + (dir / "l.csv").string() + " -o " +
                                (dir / "solved.csv").string(), dir);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_THAT(r.output, HasSubstr("50 measurements from"));
    const auto rows = ReadCsv(dir / "solved.csv");
    ASSERT_EQ(rows.size(), truth.size());
    for (std::size_t k = 0; k < rows.size(); ++k) {
      // Noiseless: exact to the library's 1e-9 plus the CSV's 9 decimals.
      EXPECT_NEAR(AngleDifference(rows[k][0], truth[k].first), 0, 2e-9) << id << " row " << k;
      EXPECT_NEAR(rows[k][1], truth[k].second, 2e-9) << id << " row " << k;
      EXPECT_LT(rows[k][2], 1e-8);
    }
  }
}

TEST(CalMarkerSolve, FlagsAnAmbiguousMeasurementAndRefusesWrongCounts) {
  const fs::path dir = FreshDir("cal-marker-test", "solve-flags");
  // Eq. (3) where its separation is 0.04 mm: the two branches there are
  // closer than q = 0.71, so a measurement between them is ambiguous.
  const MarkerShape shape = Fixture("stoll2012-eq3");
  const ConstraintResult sep = CheckConstraints(shape, {10, 2, 0.71, {}, {}, {}}).Get(4);
  const Eigen::VectorXd l = 0.5 * (shape.Value(sep.theta) + shape.Value(sep.alpha));
  const PoseSolution lib = PoseSolver(shape).Solve(l);
  ASSERT_LT(lib.second_residual - lib.residual, 0.71);
  char args[256];
  std::snprintf(args, sizeof args, "solve --shape stoll2012-eq3 -- %.17g %.17g %.17g", l(0), l(1), l(2));
  AppResult r = RunMarker(args, dir);
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("AMBIGUOUS"));
  char theta[64];
  std::snprintf(theta, sizeof theta, "theta %.6f rad", lib.theta);
  EXPECT_THAT(r.output, HasSubstr(theta));

  r = RunMarker("solve --shape stoll2012-example2 1 4", dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("2 given, but stoll2012-example2 has 3 ridges"));
  std::ofstream(dir / "bad.csv") << "1,4,8\n1,4\n";
  r = RunMarker("solve --shape stoll2012-example2 --input " + (dir / "bad.csv").string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr((dir / "bad.csv").string() + ": line 2: 2 values"));
  r = RunMarker("solve --shape stoll2012-example2", dir);
  EXPECT_EQ(r.status, 2);
}

// Ridges 2 and 3 move together and stop at theta = 0 and pi: f' = 0 there
// (parallel to u, eq. 8), and the projected curve runs back over itself.
fs::path WriteNonUniqueShape(const fs::path& dir) {
  const MarkerShape bad = MarkerShape::FromFourier(
      "back-and-forth", {RidgeCurve{{0}, {}, {}}, RidgeCurve{{3}, {1}, {}}, RidgeCurve{{6}, {1}, {}}});
  const fs::path file = dir / "back-and-forth.json";
  std::ofstream(file) << MarkerShapeToJson(bad, "breaks uniqueness").dump(2);
  return file;
}

TEST(CalMarkerSolve, RefusesAShapeThatBreaksUniqueness) {
  const fs::path dir = FreshDir("cal-marker-test", "solve-nonunique");
  const AppResult r = RunMarker("solve --shape " + WriteNonUniqueShape(dir).string() + " 0 4 7", dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("back-and-forth: breaks constraint 3"));
}

// ---- calibrate -----------------------------------------------------------------------

// A small simulated marker recording: Example 2 with a smooth per-ridge
// manufacturing error (harmonics 1-3, peak 0.3 mm) and a shift smooth over
// (x, z, phi) (peak 0.2 mm), ridge noise 0.01 mm (small so that the test
// sees the systematic error; the floor eps_theta delta l is 0.0074 rad
// against a nominal error of ~0.1 rad), 2 turns of 72 frames at the
// paper's 15 locations; 3 held-out locations inside their span, 1 outside.
class SimulatedRecording {
 public:
  static constexpr double kNoise = 0.01;

  explicit SimulatedRecording(unsigned seed = 3) : design_(Fixture("stoll2012-example2")) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> normal;
    for (int i = 0; i < 3; ++i) {
      RidgeCurve m{{0}, {}, {}};
      for (int k = 1; k <= 3; ++k) m.cos.push_back(normal(rng) / k), m.sin.push_back(normal(rng) / k);
      manufacturing_.push_back(m);
      shift_.push_back(RidgeCurve{{0}, {normal(rng)}, {normal(rng)}});
    }
    ScalePeak(manufacturing_, 0.3);
    ScalePeak(shift_, 0.2);
  }

  Eigen::VectorXd TrueShape(double theta, const MarkerLocation& w) const {
    const double field = 0.45 * w.x / 25 + 0.3 * (w.z - 50) / 30 + 0.25 * (w.phi - 45 * kDeg) / (25 * kDeg);
    Eigen::VectorXd f = design_.Value(theta);
    for (int i = 0; i < 3; ++i) f(i) += manufacturing_[std::size_t(i)].Value(theta) + field * shift_[std::size_t(i)].Value(theta);
    return f;
  }

  // With a shared offset (set_shared_offset): every location's marker sits
  // at one place on the shaft (1.5 mm), and the imaging shifts all ridges
  // along the shaft by kDepthShift mm per mm of depth from z = 50 mm (the
  // volume twin's shift grows with depth the same way, ~0.01-0.02 mm/mm).
  static constexpr double kDepthShift = 0.015;
  void set_shared_offset() { shared_offset_ = true; }

  LocationRecording Record(const MarkerLocation& w, std::mt19937& rng, double turns = 2, int per_turn = 72) const {
    std::normal_distribution<double> noise(0, kNoise);
    const double drawn = std::uniform_real_distribution<double>(-5, 5)(rng);
    const double offset = shared_offset_ ? 1.5 + kDepthShift * (w.z - 50) : drawn;
    LocationRecording r{w, {}};
    for (int k = 0; k < int(std::lround(turns * per_turn)); ++k) {
      const double theta = WrapAngle(2 * kPi * (k + 0.37) / per_turn);
      Eigen::VectorXd l = TrueShape(theta, w).array() + offset;
      for (Eigen::Index i = 0; i < 3; ++i) l(i) += noise(rng);
      r.samples.push_back({theta, 0, l});
    }
    return r;
  }

  RidgeRecording Make() const {
    std::mt19937 rng(17);
    RidgeRecording rec;
    rec.shape_id = "stoll2012-example2";
    rec.ridges = 3;
    rec.ridge_noise_mm = kNoise;
    const double xz[5][2] = {{0, 50}, {-15, 35}, {15, 35}, {-15, 65}, {15, 65}};
    for (double phi : {30.0, 45.0, 60.0})
      for (const auto& p : xz) rec.calibration.push_back(Record({p[0], p[1], phi * kDeg}, rng));
    for (const MarkerLocation& w : {MarkerLocation{5, 45, 40 * kDeg}, MarkerLocation{-8, 58, 52 * kDeg},
                                    MarkerLocation{10, 60, 35 * kDeg}, MarkerLocation{24, 78, 68 * kDeg}})
      rec.validation.push_back(Record(w, rng));
    ProvenanceRequest req;
    req.tool = "cal-marker app_test";
    rec.provenance = MakeProvenance(req);
    return rec;
  }

 private:
  // Scales the curves so that the largest |value| over theta and ridges is peak.
  static void ScalePeak(std::vector<RidgeCurve>& curves, double peak) {
    double max = 0;
    for (const RidgeCurve& c : curves)
      for (int k = 0; k < 360; ++k) max = std::max(max, std::abs(c.Value(2 * kPi * k / 360)));
    for (RidgeCurve& c : curves)
      for (auto* v : {&c.cos, &c.sin})
        for (double& a : *v) a *= peak / max;
  }

  MarkerShape design_;
  std::vector<RidgeCurve> manufacturing_, shift_;
  bool shared_offset_ = false;
};

fs::path WriteRecording(const fs::path& dir, const RidgeRecording& rec, const std::string& name = "recording.json") {
  WriteRidgeRecording(dir / name, rec);
  return dir / name;
}

TEST(CalMarkerCalibrate, DocumentLoadsBackCorrectsAsTheLibraryAndBeatsTheNominalShapeAtHeldOutLocations) {
  reporttest::TestDisplay();
  const fs::path dir = FreshDir("cal-marker-test", "calibrate");
  const SimulatedRecording sim;
  const RidgeRecording rec = sim.Make();
  const fs::path file = WriteRecording(dir, rec);
  const fs::path doc_file = dir / "marker-shape.json";
  const AppResult r = RunMarker("calibrate --recording " + file.string() + " -o " + doc_file.string() + " --report " +
                              (dir / "report").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("15 calibration and 4 held-out locations"));

  // The document is the library's fit of the same recording.
  const CalibrationDocument doc = ReadDocument(doc_file);
  EXPECT_EQ(doc.kind, DocumentKind::kMarkerShape);
  const ShapeCalibration loaded = ShapeCalibrationFromDocument(doc, doc_file.string());
  const RidgeRecording read = ReadRidgeRecording(file);
  const ShapeCalibration lib = ShapeCalibration::Fit(Fixture("stoll2012-example2"), read.calibration);
  ASSERT_EQ(loaded.corrections().size(), 15u);
  for (const LocationRecording& v : rec.validation) {
    const MarkerShape a = loaded.CorrectedShape(v.where), b = lib.CorrectedShape(v.where);
    for (double theta = 0; theta < 2 * kPi; theta += 0.1) EXPECT_LT((a.Value(theta) - b.Value(theta)).norm(), 1e-12);
  }

  // Held-out errors: recomputed here against the encoder with the library.
  const nlohmann::json& inside = doc.results.at("held_out").at("inside_span");
  EXPECT_EQ(inside.at("locations"), 3);
  const PoseSolver nominal(Fixture("stoll2012-example2"));
  double sum_nominal = 0, sum_corrected = 0;
  int frames = 0;
  for (std::size_t m = 0; m < 3; ++m) {
    const PoseSolver corrected(lib.CorrectedShape(rec.validation[m].where));
    for (const RidgeSample& s : rec.validation[m].samples) {
      sum_nominal += std::pow(AngleDifference(nominal.Solve(s.l).theta, s.theta), 2);
      sum_corrected += std::pow(AngleDifference(corrected.Solve(s.l).theta, s.theta), 2);
      ++frames;
    }
  }
  const double theta_nominal = std::sqrt(sum_nominal / frames), theta_corrected = std::sqrt(sum_corrected / frames);
  EXPECT_NEAR(inside.at("theta_rms_nominal_rad").get<double>(), theta_nominal, 1e-9);
  EXPECT_NEAR(inside.at("theta_rms_corrected_rad").get<double>(), theta_corrected, 1e-9);
  // Acceptance of issue 12: after the correction the RMS theta error is at
  // most 1/5 of the nominal shape's and within 2x the noise floor
  // eps_theta delta l of eq. (20) (Example 2: eps_theta = 0.743 everywhere).
  const double floor = SummariseErrorFactors(SampleErrorFactors(Fixture("stoll2012-example2"))).eps_theta_max *
                       SimulatedRecording::kNoise;
  EXPECT_LT(theta_corrected, theta_nominal / 5) << theta_nominal;
  EXPECT_LT(theta_corrected, 2 * floor) << floor;
  EXPECT_LT(inside.at("t_rms_corrected_mm").get<double>(), inside.at("t_rms_nominal_mm").get<double>());
  EXPECT_TRUE(doc.results.at("held_out").contains("outside_span"));

  const std::set<std::string> pngs = reporttest::ExpectReportComplete(dir / "report");
  EXPECT_EQ(pngs, (std::set<std::string>{"shape_at_locations.png", "shape_correction.png", "held_out_errors.png"}));
  const std::string html = Slurp(dir / "report" / "index.html");
  EXPECT_THAT(html, HasSubstr("interpolation error grows"));

  // solve with the document at a held-out location: the library's corrected solve.
  const MarkerLocation& w = rec.validation[0].where;
  const Eigen::VectorXd l = sim.TrueShape(1.0, w).array() + 2.0;
  const PoseSolution want = PoseSolver(lib.CorrectedShape(w)).Solve(l);
  char args[512];
  std::snprintf(args, sizeof args, "solve --calibration %s --location %.17g,%.17g,%.17g -- %.17g %.17g %.17g",
                doc_file.c_str(), w.x, w.z, w.phi / kDeg, l(0), l(1), l(2));
  const AppResult s = RunMarker(args, dir);
  ASSERT_EQ(s.status, 0) << s.output;
  char theta[64];
  std::snprintf(theta, sizeof theta, "theta %.6f rad", want.theta);
  EXPECT_THAT(s.output, HasSubstr(theta));
  EXPECT_NEAR(want.theta, 1.0, 0.02);  // the corrected shape is close to the true one

  // The document is not replaced without --force (checked before the work).
  const AppResult second = RunMarker("calibrate --recording " + file.string() + " -o " + doc_file.string(), dir);
  EXPECT_EQ(second.status, 2);
  EXPECT_THAT(second.output, HasSubstr(doc_file.string() + ": exists; pass --force"));
}

// --interpolation eq38: eq. (38) alone, recorded in the document, so the
// tracker that loads it interpolates the same way (the library's fit with
// that option, to rounding).
TEST(CalMarkerCalibrate, EquationThirtyEightAloneIsAnOptionTheDocumentRecords) {
  const fs::path dir = FreshDir("cal-marker-test", "calibrate-eq38");
  const RidgeRecording rec = SimulatedRecording().Make();
  const fs::path file = WriteRecording(dir, rec);
  const fs::path doc_file = dir / "marker-shape.json";
  const AppResult r =
      RunMarker("calibrate --recording " + file.string() + " --interpolation eq38 -o " + doc_file.string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  const CalibrationDocument doc = ReadDocument(doc_file);
  EXPECT_EQ(doc.results.at("interpolation"), "eq38");
  const ShapeCalibration loaded = ShapeCalibrationFromDocument(doc, doc_file.string());
  ShapeCalibrationOptions options;
  options.interpolation = ShapeInterpolation::kInverseDistance;
  const ShapeCalibration lib =
      ShapeCalibration::Fit(Fixture("stoll2012-example2"), ReadRidgeRecording(file).calibration, options);
  const MarkerLocation& w = rec.validation[0].where;
  for (double theta = 0; theta < 2 * kPi; theta += 0.5) {
    EXPECT_LT((loaded.CorrectedShape(w).Value(theta) - lib.CorrectedShape(w).Value(theta)).norm(), 1e-12);
  }
  const AppResult bad = RunMarker("calibrate --recording " + file.string() + " --interpolation kriging -o " +
                                      (dir / "x.json").string(), dir);
  EXPECT_EQ(bad.status, 2) << bad.output;
  EXPECT_THAT(bad.output, HasSubstr("--interpolation"));
}

// RMS of the corrected solve's t error at the held-out locations inside
// the calibrated span (the first 3), about the one mean over all held-out
// frames (the shaft offset they share).
double SharedOffsetTRms(const ShapeCalibration& cal, const RidgeRecording& rec) {
  std::vector<double> e;
  double mean = 0;
  int all = 0;
  for (std::size_t m = 0; m < rec.validation.size(); ++m) {
    const PoseSolver corrected(cal.CorrectedShape(rec.validation[m].where));
    for (const RidgeSample& s : rec.validation[m].samples) {
      const double v = corrected.Solve(s.l).t - s.t;
      mean += v, ++all;
      if (m < 3) e.push_back(v);
    }
  }
  mean /= all;
  double sum = 0;
  for (double v : e) sum += (v - mean) * (v - mean);
  return std::sqrt(sum / double(e.size()));
}

// --shared-shaft-offset: the locations share one place on the shaft, so
// the shift along it that changes with depth (here 0.015 mm per mm, +-0.2
// mm over the held-out locations) is corrected with the rest; the document
// records the choice and is the library's fit with that option, the
// held-out t is taken about one mean, and it is the noise's, not the
// shift's.
TEST(CalMarkerCalibrate, ASharedShaftOffsetCorrectsTheShiftAlongTheShaftAndIsRecorded) {
  const fs::path dir = FreshDir("cal-marker-test", "calibrate-shared-offset");
  SimulatedRecording sim;
  sim.set_shared_offset();
  const RidgeRecording rec = sim.Make();
  const fs::path file = WriteRecording(dir, rec);
  const fs::path shared_file = dir / "shared.json", own_file = dir / "own.json";
  const AppResult shared =
      RunMarker("calibrate --recording " + file.string() + " --shared-shaft-offset -o " + shared_file.string(), dir);
  ASSERT_EQ(shared.status, 0) << shared.output;
  EXPECT_THAT(shared.output, HasSubstr("one shaft offset shared by the locations"));
  const AppResult own = RunMarker("calibrate --recording " + file.string() + " -o " + own_file.string(), dir);
  ASSERT_EQ(own.status, 0) << own.output;
  EXPECT_THAT(own.output, HasSubstr("each location's shaft offset its own unknown"));

  const CalibrationDocument shared_doc = ReadDocument(shared_file), own_doc = ReadDocument(own_file);
  EXPECT_EQ(shared_doc.results.at("shared_shaft_offset"), true);
  EXPECT_EQ(own_doc.results.at("shared_shaft_offset"), false);
  EXPECT_THAT(shared_doc.provenance.command_line, ::testing::Contains("--shared-shaft-offset"));
  const ShapeCalibration loaded = ShapeCalibrationFromDocument(shared_doc, shared_file.string());
  ShapeCalibrationOptions options;
  options.shared_shaft_offset = true;
  const RidgeRecording read = ReadRidgeRecording(file);
  const ShapeCalibration lib = ShapeCalibration::Fit(Fixture("stoll2012-example2"), read.calibration, options);
  for (const LocationRecording& v : rec.validation)
    for (double theta = 0; theta < 2 * kPi; theta += 0.5)
      EXPECT_LT((loaded.CorrectedShape(v.where).Value(theta) - lib.CorrectedShape(v.where).Value(theta)).norm(), 1e-12);

  // The held-out t about one mean: the document's figure is the library's.
  const double t_shared = SharedOffsetTRms(lib, read);
  const double t_own = SharedOffsetTRms(ShapeCalibrationFromDocument(own_doc, own_file.string()), read);
  EXPECT_NEAR(shared_doc.results.at("held_out").at("inside_span").at("t_rms_corrected_mm").get<double>(), t_shared,
              1e-9);
  // The shift's spread over the three held-out depths (45, 58, 60 mm):
  // 0.015 x 6.6 mm = 0.10 mm RMS, which the per-location offsets leave in
  // t and the shared offset corrects, down to the noise's eps_t delta l
  // (0.58 x 0.01 mm) and the interpolation's error (the affine trend
  // carries a linear shift exactly): well below half of it.
  EXPECT_GT(t_own, 0.08) << t_own;
  EXPECT_LT(t_shared, 0.5 * t_own) << t_shared;
  EXPECT_LT(t_shared, 0.03) << t_shared;
  // theta moves with the part common to all ridges only through the solve: unchanged.
  EXPECT_NEAR(shared_doc.results.at("held_out").at("inside_span").at("theta_rms_corrected_rad").get<double>(),
              own_doc.results.at("held_out").at("inside_span").at("theta_rms_corrected_rad").get<double>(), 1e-3);
}

TEST(CalMarkerCalibrate, BadRecordingsAreRefusedByNameAndNothingIsWritten) {
  const fs::path dir = FreshDir("cal-marker-test", "calibrate-bad");
  const SimulatedRecording sim;
  const RidgeRecording good = sim.Make();
  const fs::path out = dir / "marker-shape.json";
  auto expect_refused = [&](const RidgeRecording& rec, const std::string& name, const std::string& message) {
    const fs::path file = WriteRecording(dir, rec, name);
    const AppResult r = RunMarker("calibrate --recording " + file.string() + " -o " + out.string(), dir);
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_THAT(r.output, HasSubstr(file.string())) << name;
    EXPECT_THAT(r.output, HasSubstr(message)) << name;
    EXPECT_FALSE(fs::exists(out)) << name;
  };
  RidgeRecording short_turn = good;
  short_turn.calibration[4].samples.resize(48);  // 2/3 of a turn
  expect_refused(short_turn, "short.json", "location 4");
  RidgeRecording missing = good;
  for (RidgeSample& s : missing.calibration[7].samples) s.l(1) = std::numeric_limits<double>::quiet_NaN();
  expect_refused(missing, "missing.json", "ridge 1 is detected in only 0");

  std::ofstream(dir / "cut.json") << Slurp(WriteRecording(dir, good, "whole.json")).substr(0, 3000);
  AppResult r = RunMarker("calibrate --recording " + (dir / "cut.json").string() + " -o " + out.string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr((dir / "cut.json").string()));
  r = RunMarker("calibrate --recording " + (dir / "whole.json").string() + " --shape " + WriteNonUniqueShape(dir).string() +
              " -o " + out.string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("back-and-forth: breaks constraint 3"));
  EXPECT_FALSE(fs::exists(out));
}

// --bench records on the marker bench first (a short protocol: 2 turns of
// 60 frames, 2 held-out locations), then calibrates from the run's recording.
TEST(CalMarkerCalibrate, RecordsOnTheBenchThenCalibrates) {
  const fs::path dir = FreshDir("cal-marker-test", "calibrate-bench");
  const fs::path out = dir / "marker-shape.json";
  AppResult r = RunMarker("calibrate --bench marker-simm --run-dir " + (dir / "run").string() + " -o " + out.string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("marker-simm"));
  r = RunMarker("calibrate --bench marker-sim --run-dir " + (dir / "run").string() +
                    " --turns 2 --frames-per-turn 60 --validation-locations 2 -o " + out.string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("calibration location 15/15"));
  const RidgeRecording recorded = ReadRidgeRecording(dir / "run" / "ridges.json");
  EXPECT_EQ(recorded.calibration.size(), 15u);
  EXPECT_EQ(recorded.validation.size(), 2u);
  const CalibrationDocument doc = ReadDocument(out);
  const ShapeCalibration loaded = ShapeCalibrationFromDocument(doc, out.string());
  const ShapeCalibration lib = ShapeCalibration::Fit(Fixture("stoll2012-example2"), recorded.calibration);
  const MarkerLocation& w = recorded.validation[0].where;
  for (double theta = 0; theta < 2 * kPi; theta += 0.1)
    EXPECT_LT((loaded.CorrectedShape(w).Value(theta) - lib.CorrectedShape(w).Value(theta)).norm(), 1e-12);
  EXPECT_EQ(doc.results.at("held_out").at("inside_span").at("locations"), 2);
  EXPECT_TRUE(doc.results.at("skipped_locations").empty());
  // A location where the bench's ridges were measured too rarely is named
  // and left out (as --volumes does); here every location has 121 frames,
  // so asking for 200 leaves none, which is refused naming them.
  const fs::path none = dir / "none.json";
  r = RunMarker("calibrate --bench marker-sim --run-dir " + (dir / "run").string() + " --resume --min-frames 200 -o " +
                    none.string(), dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("calibration-06 (-15.0, 35.0 mm, 45.0 deg): SKIPPED, ridge 0 measured in 121 of "
                                  "121 frames (needs 200)"));
  EXPECT_THAT(r.output, HasSubstr("0 usable calibration locations remain, the calibration needs at least 4"));
  EXPECT_FALSE(fs::exists(none));
}

// ---------------------------------------------------------------- --volumes

// A small run of the volume-twin bench that keeps its volumes: the first 6
// calibration locations (5 at 30 deg pitch, one at 45: the fewest that
// span (x, z, phi)), 2 turns of 24 frames. Recorded once for the tests
// below (~300 volumes); each test copies what it breaks.
const fs::path& RecordedVolumeRun() {
  static const fs::path run = [] {
    // A folder per test: ctest runs each test in its own process, in
    // parallel, and each records its own run.
    const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    const fs::path dir = FreshDir("cal-marker-test", "volume-run-" + test);
    std::ifstream in(std::string(CALBENCH_FIXTURES_DIR) + "/benches/marker-volume-sim.json");
    const nlohmann::json bench = nlohmann::json::parse(in);  // the shipped bench, in a smaller box
    // The bench's own box: in a smaller one the deepest locations (z 65 mm,
    // where the beam is widest) keep too few tracked frames for the shape fit.
    nlohmann::json small = bench;
    rigs::MarkerRig rig = rigs::LoadMarkerRigJson(small, "marker-volume-sim", CALBENCH_FIXTURES_DIR);
    rigs::MarkerParams p = rig.acquisition;
    p.turns = 2;
    p.frames_per_turn = 24;
    p.validation_locations = 0;
    p.keep_volumes = true;
    rigs::RunControl control;
    control.before_step = [&](std::size_t step) {
      if (step == 1 + 3 * 6) control.abort_requested = true;  // before the 7th location
    };
    const rigs::RunResult r = rigs::StartMarkerRun(rig, p, dir / "run", {"test", "tester", "", ""}, control);
    EXPECT_EQ(r.status, rigs::RunStatus::aborted) << r.message;
    return dir / "run";
  }();
  return run;
}

// The turn tracker keeps 15-30 of a location's 49 frames on this bench
// (turn_tracking.h: misses at depth, jumps, the first tentative frames).
const std::string kMinFrames = " --min-frames 12";

// Every shape coefficient and order of two marker-shape documents.
void ExpectSameCalibration(const fs::path& a, const fs::path& b) {
  const ShapeCalibration x = ShapeCalibrationFromDocument(ReadDocument(a), a.string());
  const ShapeCalibration y = ShapeCalibrationFromDocument(ReadDocument(b), b.string());
  ASSERT_EQ(x.corrections().size(), y.corrections().size());
  for (std::size_t m = 0; m < x.corrections().size(); ++m) {
    const LocationCorrection &p = x.corrections()[m], &q = y.corrections()[m];
    EXPECT_EQ(p.where.x, q.where.x);
    EXPECT_EQ(p.where.z, q.where.z);
    EXPECT_EQ(p.where.phi, q.where.phi);
    EXPECT_EQ(p.order, q.order) << m;
    EXPECT_EQ(p.cv_rms, q.cv_rms) << m;
    for (double theta = 0; theta < 2 * kPi; theta += 0.1)
      EXPECT_EQ(x.CorrectedShape(p.where).Value(theta), y.CorrectedShape(q.where).Value(theta)) << m;
  }
}

// The live run's ridge frames (ridges.json: the bench tracked each turn in
// the volumes it kept) and the volumes read back and tracked by
// calibrate --volumes give the same calibration, coefficient for
// coefficient: the files hold the voxels the bench tracked, the manifests
// everything the tracking needs, and after the ridge frames both take one
// code path. Progress names every location.
TEST(CalMarkerCalibrate, FromRecordedVolumesAsTheLiveRun) {
  const fs::path run = RecordedVolumeRun();
  const fs::path dir = FreshDir("cal-marker-test", "calibrate-volumes");
  AppResult r = RunMarker("calibrate --recording " + (run / "ridges.json").string() + kMinFrames + " -o " +
                              (dir / "live.json").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  r = RunMarker("calibrate --volumes " + (run / "volumes").string() + kMinFrames + " -o " + (dir / "read.json").string(),
                dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("6 recorded locations"));
  for (int m = 0; m < 6; ++m) EXPECT_THAT(r.output, HasSubstr("calibration-0" + std::to_string(m) + " ("));
  EXPECT_THAT(r.output, HasSubstr("49 frames"));
  ExpectSameCalibration(dir / "live.json", dir / "read.json");
  const CalibrationDocument doc = ReadDocument(dir / "read.json");
  EXPECT_TRUE(doc.results.at("volumes").at("skipped").empty());
}

void Copy(const fs::path& from, const fs::path& to) {
  fs::copy(from, to, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
}

void EditManifest(const fs::path& folder, const std::function<void(nlohmann::json&)>& edit) {
  const fs::path file = folder / "manifest.json";
  nlohmann::json j = nlohmann::json::parse(Slurp(file));
  edit(j);
  std::ofstream(file) << j.dump();
}

// Bad input, per location, named; the run goes on while 4 calibration
// locations spanning (x, z, phi) remain: a corrupt manifest, a manifest
// whose grid is not its files' (every frame unusable), a missing and a
// truncated volume among a location's frames (named; the location keeps
// its other frames). With a third location cut to 20 frames (too few
// tracked) only 3 remain: exit 1, naming the three and why.
TEST(CalMarkerCalibrate, BadRecordedVolumesAreNamedPerLocation) {
  const fs::path run = RecordedVolumeRun();
  const fs::path dir = FreshDir("cal-marker-test", "calibrate-volumes-bad");
  const fs::path bad = dir / "volumes";
  Copy(run / "volumes", bad);
  std::ofstream(bad / "calibration-03" / "manifest.json") << "{\"kind\": \"marker-volume-location\", ";
  EditManifest(bad / "calibration-04", [](nlohmann::json& j) { j["volume"]["size"] = {80, 48, 95}; });
  fs::remove(bad / "calibration-01" / "frame-020.mha");
  fs::resize_file(bad / "calibration-01" / "frame-021.mha", 500);
  const fs::path out = dir / "marker-shape.json";
  AppResult r = RunMarker("calibrate --volumes " + bad.string() + kMinFrames + " -o " + out.string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("calibration-03: SKIPPED"));
  EXPECT_THAT(r.output, HasSubstr("calibration-03/manifest.json"));
  EXPECT_THAT(r.output, HasSubstr("calibration-04 ("));
  EXPECT_THAT(r.output, HasSubstr("size 80 x 48 x 96 voxels, the manifest says 80 x 48 x 95"));
  EXPECT_THAT(r.output, HasSubstr("2 unusable volume files (first: frame 20"));
  EXPECT_THAT(r.output, HasSubstr("frame-020.mha"));
  const CalibrationDocument doc = ReadDocument(out);
  const nlohmann::json& skipped = doc.results.at("volumes").at("skipped");
  ASSERT_EQ(skipped.size(), 2u);
  EXPECT_EQ(skipped[0].at("location"), "calibration-03");
  EXPECT_EQ(skipped[1].at("location"), "calibration-04");
  EXPECT_THAT(skipped[1].at("reason").get<std::string>(), HasSubstr("too few tracked frames: a ridge in 0 of 49 frames"));
  EXPECT_EQ(ShapeCalibrationFromDocument(doc, out.string()).corrections().size(), 4u);

  EditManifest(bad / "calibration-02", [](nlohmann::json& j) {
    nlohmann::json& f = j["frames"];
    f.erase(f.begin() + 10, f.end());
  });
  const fs::path out2 = dir / "marker-shape-2.json";
  r = RunMarker("calibrate --volumes " + bad.string() + kMinFrames + " -o " + out2.string(), dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("3 usable calibration locations remain"));
  EXPECT_THAT(r.output, HasSubstr("calibration-02: too few tracked frames"));
  EXPECT_THAT(r.output, HasSubstr("of 10 frames (needs 12)"));
  EXPECT_THAT(r.output, HasSubstr("calibration-03: "));
  EXPECT_THAT(r.output, HasSubstr("calibration-04: too few tracked frames"));
  EXPECT_FALSE(fs::exists(out2));

  r = RunMarker("calibrate --volumes " + dir.string() + "/nowhere -o " + out2.string(), dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("nowhere: not a folder of recorded locations"));
  r = RunMarker("calibrate --volumes " + bad.string() + " --recording x.json -o " + out2.string(), dir);
  EXPECT_EQ(r.status, 2) << r.output;
  // Keeping volumes needs a bench that images them (refused before anything moves).
  r = RunMarker("calibrate --bench marker-sim --keep-volumes --run-dir " + (dir / "run").string() + " -o " +
                    out2.string(), dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("keep_volumes: the ridge source ridge_volume images no volumes"));
  EXPECT_FALSE(fs::exists(dir / "run" / "run.jsonl"));
  r = RunMarker("calibrate --bench marker-sim --resume --keep-volumes --run-dir " + (dir / "run").string() + " -o " +
                    out2.string(), dir);
  EXPECT_EQ(r.status, 2) << r.output;
}

// ---- output (apps/common) ---------------------------------------------------------------

// Standard output closed under the program (`cal-marker ... | head -1`, the
// reader gone): exit 1 saying so, not a silent death by SIGPIPE, and the
// curves, written after the printed analysis, are not written.
TEST(CalMarkerOutput, AClosedStandardOutputStopsTheWorkWithNothingWritten) {
  const fs::path dir = FreshDir("cal-marker-test", "closed-stdout");
  const AppResult r =
      apptest::RunIntoClosedPipe(kApp, "analyze stoll2012-example2 --curves " + (dir / "curves").string(), dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("cal-marker: standard output was closed"));
  EXPECT_THAT(r.output, HasSubstr("nothing written"));
  EXPECT_FALSE(fs::exists(dir / "curves" / "error_factors.csv"));
}

}  // namespace
}  // namespace calbench
