// eval-chain evaluate, run as a process on recorded logs made from
// simulations with known truth.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include "apps/eval-chain/report_page.h"
#include "libcal/chain/chain_log.h"
#include "libcal/chain/evaluation.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/provenance.h"
#include "libcal/report/figures.h"
#include "tests/apps/cal-intrinsics/run_app.h"
#include "tests/libcal/chain/chain_sim.h"

namespace calbench {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

const std::string kApp = CALBENCH_BINARY_DIR "/apps/eval-chain/eval-chain";

apptest::AppResult RunEvalChain(const std::string& args, const fs::path& dir) {
  const fs::path log = dir / "out.txt";
  const std::string cmd = kApp + " " + args + " > " + log.string() + " 2>&1";
  const int raw = std::system(cmd.c_str());
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, apptest::Slurp(log)};
}

void Write(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

chain::ChainLog RobotLog(int samples, bool roll_only = false) {
  chain::test::ChainSimOptions o;
  o.samples = samples;
  o.wrist_roll_only = roll_only;
  const chain::test::ChainTruth t = chain::test::SimulateChain(o);
  chain::ChainLog log;
  log.protocol = chain::ChainProtocol::kRobotChain;
  log.robot = t.samples;
  for (const auto& s : t.samples) log.time_s.push_back(s.time_s);
  log.T_wrist_marker_nominal = t.T_wrist_marker;
  log.conditions = {{"medium", "water tank"}};
  log.frames = {{"robot", "ur5_base"}, {"image", "us_volume"}};
  return log;
}

// The needle paper's stage-steps test with a known error per point.
chain::ChainLog StageLog(std::vector<double>* known) {
  chain::ChainLog log;
  log.protocol = chain::ChainProtocol::kStageSteps;
  std::mt19937 rng(4);
  std::normal_distribution<double> g(0, 0.6);
  const Eigen::Vector3d d(0, std::cos(0.73), std::sin(0.73));
  for (int depth = 10; depth <= 20; depth += 10)
    for (int k = 0; k < 13; ++k) {
      chain::StageStepSample s;
      s.index = int(log.stage.size());
      s.stage_mm = 2.0 * k;
      const Eigen::Vector3d hit(-12 + 2.0 * k, depth, 0);
      s.needle_point = hit - 25 * d;
      s.needle_direction = d;
      const Eigen::Vector2d err(g(rng), g(rng));
      s.segmented = hit.head<2>() + err;
      known->push_back(err.norm());
      log.stage.push_back(s);
      log.time_s.push_back(s.index);
    }
  return log;
}

TEST(EvalChain, RobotChainLogPrintsTableOneAndWritesTheDocument) {
  const fs::path dir = apptest::FreshDir("eval_chain", "robot");
  const chain::ChainLog log = RobotLog(120);
  Write(dir / "run.csv", chain::ChainLogCsv(log));
  const apptest::AppResult r = RunEvalChain("evaluate --protocol robot-chain " + (dir / "run.csv").string() + " -o " +
                                       (dir / "eval.json").string() + " --folds 4",
                                   dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("TABLE I"));
  EXPECT_THAT(r.output, HasSubstr("std theta (rad)"));
  EXPECT_THAT(r.output, HasSubstr("4-fold held-out validation"));
  const CalibrationDocument doc = ReadDocument(dir / "eval.json");
  EXPECT_EQ(doc.kind, DocumentKind::kChainEvaluation);
  // The printed and written figures are the library's for this log.
  chain::ChainLog read = chain::ReadChainLog(dir / "run.csv");
  const chain::ChainEvaluation e = chain::EvaluateChainLog(read, {.folds = 4});
  EXPECT_DOUBLE_EQ(doc.results.at("joint").at("table_I").at("mean_position_error_mm").get<double>(),
                   e.robot->joint_table.mean_position_error);
  char mean[32];
  std::snprintf(mean, sizeof mean, "%.2f", e.robot->joint_table.mean_position_error);
  EXPECT_THAT(r.output, HasSubstr(std::string("joint AX=ZB  ") ));
  EXPECT_THAT(r.output, HasSubstr(mean));
  // The paper's noise: mean position error near E|N(0, diag(0.5, 0.6, 0.6)^2)| ~ 0.93 mm.
  EXPECT_NEAR(e.robot->joint_table.mean_position_error, 0.93, 0.2);
  // An existing document is not replaced without --force.
  const apptest::AppResult again = RunEvalChain("evaluate --protocol robot-chain " + (dir / "run.csv").string() + " -o " +
                                           (dir / "eval.json").string(),
                                       dir);
  EXPECT_EQ(again.status, 2);
  EXPECT_THAT(again.output, HasSubstr("eval.json: exists; pass --force"));
}

TEST(EvalChain, StageStepsJsonLogGivesTheKnownErrors) {
  const fs::path dir = apptest::FreshDir("eval_chain", "stage");
  std::vector<double> known;
  const chain::ChainLog log = StageLog(&known);
  Write(dir / "stage.json", chain::ChainLogJson(log).dump(1));
  const apptest::AppResult r = RunEvalChain("evaluate --protocol stage-steps " + (dir / "stage.json").string() + " -o " +
                                       (dir / "eval.json").string(),
                                   dir);
  ASSERT_EQ(r.status, 0) << r.output;
  const CalibrationDocument doc = ReadDocument(dir / "eval.json");
  EXPECT_NEAR(doc.results.at("stage_steps").at("error_mm").at("mean").get<double>(), chain::Mean(known), 1e-9);
  EXPECT_NEAR(doc.results.at("stage_steps").at("error_mm").at("std").get<double>(), chain::SampleStd(known), 1e-9);
  char text[64];
  std::snprintf(text, sizeof text, "%.2f +- %.2f", chain::Mean(known), chain::SampleStd(known));
  EXPECT_THAT(r.output, HasSubstr(text));
}

// Standard output closed under the program (`eval-chain evaluate ... | head
// -1`, the reader gone): exit 1 saying so, not a silent death by SIGPIPE,
// and the evaluation, written after the printed tables, is not written.
TEST(EvalChain, AClosedStandardOutputStopsTheWorkWithNothingWritten) {
  const fs::path dir = apptest::FreshDir("eval_chain", "closed_stdout");
  std::vector<double> known;
  Write(dir / "stage.csv", chain::ChainLogCsv(StageLog(&known)));
  const apptest::AppResult r = apptest::RunIntoClosedPipe(
      kApp, "evaluate --protocol stage-steps " + (dir / "stage.csv").string() + " -o " + (dir / "eval.json").string(),
      dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("eval-chain: standard output was closed"));
  EXPECT_THAT(r.output, HasSubstr("nothing written"));
  EXPECT_FALSE(fs::exists(dir / "eval.json"));
}

TEST(EvalChain, BadInputIsNamed) {
  const fs::path dir = apptest::FreshDir("eval_chain", "bad");
  // A gap in the log.
  Write(dir / "gap.csv",
        "# protocol: pivot\n# units: length=mm angle=rad\n"
        "sample,time_s,tracker_tx,tracker_ty,tracker_tz,tracker_rx,tracker_ry,tracker_rz\n"
        "0,0,1,2,3,0.1,0,0\n1,0.1,1,2,3,0,0.1,0\n3,0.3,1,2,3,0,0,0.1\n");
  apptest::AppResult r = RunEvalChain("evaluate --protocol pivot " + (dir / "gap.csv").string() + " -o " + (dir / "e.json").string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("gap.csv: line 6: sample 3 follows sample 1: the log has a gap"));
  // Too few poses.
  Write(dir / "few.csv", chain::ChainLogCsv(RobotLog(4)));
  r = RunEvalChain("evaluate --protocol robot-chain " + (dir / "few.csv").string() + " -o " + (dir / "e.json").string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("few.csv: too few poses: 4 usable"));
  // Rotation about one axis, no nominal mount: AX = ZB degenerate.
  chain::ChainLog roll = RobotLog(30, true);
  roll.T_wrist_marker_nominal.reset();
  Write(dir / "roll.csv", chain::ChainLogCsv(roll));
  r = RunEvalChain("evaluate --protocol robot-chain " + (dir / "roll.csv").string() + " -o " + (dir / "e.json").string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("roll.csv: poses without rotation diversity: the wrist rotates only about the axis"));
  // The wrong protocol for the log.
  r = RunEvalChain("evaluate --protocol grid " + (dir / "roll.csv").string() + " -o " + (dir / "e.json").string(), dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("records the robot-chain protocol"));
  EXPECT_FALSE(fs::exists(dir / "e.json"));
}

TEST(EvalChain, ReportFiguresDrawTheTrackingAndErrorMaps) {
  const chain::ChainLog log = RobotLog(40);
  const chain::ChainEvaluation e = chain::EvaluateChainLog(log, {.folds = 0});
  const ChainFigures f = MakeChainFigures(log, e);
  ASSERT_EQ(f.plots.size(), 3u);
  EXPECT_EQ(f.plots[0].first, "fig20_position.png");
  // Fig. 20: tracker and robot series per coordinate; the robot's x in the
  // image frame differs from the tracker's by the chain error only.
  const report::PlotSpec& p = f.plots[0].second;
  ASSERT_EQ(p.series.size(), 6u);
  double worst = 0;
  for (size_t i = 0; i < p.series[0].y.size(); ++i) worst = std::max(worst, std::abs(p.series[0].y[i] - p.series[1].y[i]));
  EXPECT_LT(worst, 5 * 0.5);  // 5 sigma of the x noise
  EXPECT_GT(worst, 0.5);
  std::vector<double> known;
  const chain::ChainLog stage = StageLog(&known);
  const ChainFigures s = MakeChainFigures(stage, chain::EvaluateChainLog(stage));
  ASSERT_EQ(s.fields.size(), 1u);
  ASSERT_EQ(s.fields[0].second.groups[0].arrows.size(), 26u);
  EXPECT_NEAR(s.fields[0].second.groups[0].arrows[3].delta.norm(), known[3], 1e-9);
}

TEST(EvalChain, ReportPageIsWrittenWithItsFigures) {
  const fs::path dir = apptest::FreshDir("eval_chain", "report");
  std::vector<double> known;
  Write(dir / "stage.csv", chain::ChainLogCsv(StageLog(&known)));
  const apptest::AppResult r = RunEvalChain("evaluate --protocol stage-steps " + (dir / "stage.csv").string() + " -o " +
                                       (dir / "eval.json").string() + " --report-dir " + (dir / "page").string(),
                                   dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir / "page" / "index.html"));
  const report::PngSummary png = report::InspectPng(dir / "page" / "fig11_error_map.png");
  EXPECT_GT(png.coloured, 0.0005);  // arrows drawn
}

// A budget of known terms: predicted = sqrt(0.3^2 + 0.4^2 + 1.2^2) = 1.3 mm.
chain::ErrorBudget KnownBudget() {
  return chain::MakeErrorBudget("intersection vs segmented point",
                                {{"camera intrinsics", true, 0.3}, {"camera-to-transducer", true, 0.4},
                                 {"segmentation noise", false, 1.2}},
                                1.1);
}

// A recorded log has no budget: the output and the document say so; with
// --budget a run's evaluation document gives it, recorded as given.
TEST(EvalChain, RecordedLogHasNoBudgetUnlessGiven) {
  const fs::path dir = apptest::FreshDir("eval_chain", "budget");
  std::vector<double> known;
  const chain::ChainLog log = StageLog(&known);
  Write(dir / "stage.csv", chain::ChainLogCsv(log));
  apptest::AppResult r = RunEvalChain("evaluate --protocol stage-steps " + (dir / "stage.csv").string() + " -o " +
                                          (dir / "plain.json").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("no error budget: a recorded log carries no calibration covariances"));
  const CalibrationDocument plain = ReadDocument(dir / "plain.json");
  EXPECT_FALSE(plain.results.at("error_budget").at("available").get<bool>());

  // The run's document, as eval-chain run writes it.
  chain::ChainEvaluation e = chain::EvaluateChainLog(log, {.folds = 5, .budget = KnownBudget()});
  ProvenanceRequest request;
  request.tool = "eval-chain";
  WriteDocument(dir / "run-eval.json", chain::MakeChainEvaluationDocument(log, e, MakeProvenance(request)));
  r = RunEvalChain("evaluate --protocol stage-steps " + (dir / "stage.csv").string() + " --budget " +
                       (dir / "run-eval.json").string() + " -o " + (dir / "with.json").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("Error budget: intersection vs segmented point"));
  EXPECT_THAT(r.output, HasSubstr("measured / predicted 0.85"));  // 1.1 / 1.3
  const nlohmann::json b = ReadDocument(dir / "with.json").results.at("error_budget");
  EXPECT_TRUE(b.at("available").get<bool>());
  EXPECT_DOUBLE_EQ(b.at("predicted_rms_mm").get<double>(), 1.3);
  EXPECT_DOUBLE_EQ(b.at("measured_rms_mm").get<double>(), 1.1);
  ASSERT_EQ(b.at("terms").size(), 3u);
  EXPECT_EQ(b.at("terms").at(2).at("source"), "segmentation noise");
  EXPECT_FALSE(b.at("terms").at(2).at("common").get<bool>());
  EXPECT_NEAR(b.at("terms").at(2).at("variance_share").get<double>(), 1.44 / 1.69, 1e-12);
  // The figures are the log's either way.
  EXPECT_EQ(ReadDocument(dir / "with.json").results.at("stage_steps"), plain.results.at("stage_steps"));

  // --budget of a document without one is refused, naming it.
  r = RunEvalChain("evaluate --protocol stage-steps " + (dir / "stage.csv").string() + " --budget " +
                       (dir / "plain.json").string() + " -o " + (dir / "no.json").string(), dir);
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.output, HasSubstr("plain.json: results.error_budget: the document holds no error budget"));
  EXPECT_FALSE(fs::exists(dir / "no.json"));
}

// The budget's bars: one per source, then predicted and measured, as tall
// as the figures.
TEST(EvalChain, BudgetFigureShowsEverySourceBesideTheMeasured) {
  std::vector<double> known;
  const chain::ChainLog log = StageLog(&known);
  const ChainFigures f = MakeChainFigures(log, chain::EvaluateChainLog(log, {.folds = 0, .budget = KnownBudget()}));
  const auto it = std::find_if(f.bars.begin(), f.bars.end(), [](const auto& p) { return p.first == "error_budget.png"; });
  ASSERT_NE(it, f.bars.end());
  const std::vector<report::Bar>& bars = it->second.bars;
  ASSERT_EQ(bars.size(), 5u);
  const double heights[] = {0.3, 0.4, 1.2, 1.3, 1.1};
  for (size_t i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(bars[i].value, heights[i]) << bars[i].label;
  EXPECT_THAT(bars[3].label, HasSubstr("predicted"));
  EXPECT_THAT(bars[4].label, HasSubstr("measured"));
  // Without a budget, no such figure.
  const ChainFigures none = MakeChainFigures(log, chain::EvaluateChainLog(log, {.folds = 0}));
  EXPECT_TRUE(std::none_of(none.bars.begin(), none.bars.end(), [](const auto& p) { return p.first == "error_budget.png"; }));
}

}  // namespace
}  // namespace calbench
