// eval-chain run, as a process, on the simulated benches (cheap parameters
// through --set): the live figures are those of `eval-chain evaluate` of the
// run's chain-log.csv, the budget is in the document, and bad input (a
// bench without the protocol's section, a missing calibration, a run
// folder holding a run, a run that stops) is refused or ends by name.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "libcal/chain/chain_log.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"
#include "tests/apps/cal-intrinsics/run_app.h"
#include "tests/rigs/protocol/needle_test_bench.h"

namespace calbench {
namespace {

using ::testing::HasSubstr;
using nlohmann::json;
namespace fs = std::filesystem;

const std::string kApp = CALBENCH_BINARY_DIR "/apps/eval-chain/eval-chain";
const fs::path kBenches = fs::path(CALBENCH_FIXTURES_DIR) / "benches";

apptest::AppResult RunEvalChain(const std::string& args, const fs::path& dir) {
  return apptest::RunProgram(kApp, args, dir);
}

// Every figure of two evaluation documents, without what names the input.
json Figures(const fs::path& document) {
  const CalibrationDocument d = ReadDocument(document);
  json results = d.results;
  results.erase("source");
  json residuals = json::array(), transforms = json::array();
  for (const ResidualSummary& r : d.residuals)
    residuals.push_back(json::array({r.name, r.count, r.rms, r.mean, r.max, r.percentiles.at(0).value, r.extra}));
  for (const NamedTransform& t : d.transforms) {
    const Eigen::Matrix4d m = t.transform.matrix();
    transforms.push_back({t.name, std::vector<double>(m.data(), m.data() + 16)});
  }
  return {{"results", results}, {"residuals", residuals}, {"transforms", transforms}};
}

// The live run's document against evaluate of its recorded log: every
// number identical; with --budget the whole of the results too.
void ExpectEvaluateGivesTheRunsFigures(const std::string& protocol, const fs::path& dir) {
  const std::string log = (dir / "run" / "chain-log.csv").string();
  const apptest::AppResult r =
      RunEvalChain("evaluate --protocol " + protocol + " " + log + " -o " + (dir / "recorded.json").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("no error budget: a recorded log carries no calibration covariances"));
  json live = Figures(dir / "live.json"), recorded = Figures(dir / "recorded.json");
  EXPECT_TRUE(live["results"]["error_budget"]["available"].get<bool>());
  EXPECT_FALSE(recorded["results"]["error_budget"]["available"].get<bool>());
  live["results"].erase("error_budget");
  recorded["results"].erase("error_budget");
  EXPECT_EQ(live, recorded);
  const apptest::AppResult b = RunEvalChain("evaluate --protocol " + protocol + " " + log + " --budget " +
                                       (dir / "live.json").string() + " -o " + (dir / "with-budget.json").string(),
                                   dir);
  ASSERT_EQ(b.status, 0) << b.output;
  EXPECT_EQ(Figures(dir / "live.json"), Figures(dir / "with-budget.json"));
}

// The budget as the document records it: its terms add up to the predicted
// RMS, and its measured RMS is the evaluation's figure for the quantity.
void ExpectBudget(const json& budget, double measured_rms_mm) {
  ASSERT_TRUE(budget.at("available").get<bool>()) << budget.dump();
  double sum = 0;
  ASSERT_FALSE(budget.at("terms").empty());
  for (const json& t : budget.at("terms")) sum += std::pow(t.at("rms_mm").get<double>(), 2);
  EXPECT_NEAR(budget.at("predicted_rms_mm").get<double>(), std::sqrt(sum), 1e-12);
  EXPECT_GT(budget.at("predicted_rms_mm").get<double>(), 0);
  EXPECT_DOUBLE_EQ(budget.at("measured_rms_mm").get<double>(), measured_rms_mm);
}

// ---- robot-chain ------------------------------------------------------------------

// The bench's 48 poses without the ISO 9283 cycles: ~20 samples, enough for
// the joint solve, a few seconds.
const std::string kRobotCheap = " --set visit_cycles=0";

TEST(EvalChainRun, RobotChainLiveFiguresAreThoseOfItsRecordedLog) {
  const fs::path dir = apptest::FreshDir("eval_chain_run", "robot");
  const apptest::AppResult r = apptest::RunPiped(
      kApp, "run --protocol robot-chain --bench robot-chain-sim --run-dir " + (dir / "run").string() + " -o " +
                (dir / "live.json").string() + kRobotCheap);
  ASSERT_EQ(r.status, 0) << r.output;
  // Progress per pose, then the tables (through a pipe: flushed in order).
  EXPECT_THAT(r.output, HasSubstr("no --marker-shape: the marker tracker uses the design's nominal shape"));
  const size_t progress = r.output.find("pose 47/48");
  ASSERT_NE(progress, std::string::npos) << r.output;
  EXPECT_LT(progress, r.output.find("TABLE I"));
  EXPECT_THAT(r.output, HasSubstr("Error budget: chain position error"));
  EXPECT_TRUE(fs::exists(dir / "run" / "run.jsonl"));
  const json truth = ReadJsonFile((dir / "run" / "truth.json").string());
  EXPECT_TRUE(truth.contains("T_robot_image"));
  const CalibrationDocument doc = ReadDocument(dir / "live.json");
  const json& results = doc.results;
  const json& table = results.contains("joint") ? results.at("joint").at("table_I") : results.at("two_step").at("table_I");
  ExpectBudget(results.at("error_budget"), table.at("rms_position_error_mm").get<double>());
  ExpectEvaluateGivesTheRunsFigures("robot-chain", dir);
}

TEST(EvalChainRun, RefusesBadInputByName) {
  const fs::path dir = apptest::FreshDir("eval_chain_run", "bad");
  // A bench without the protocol's section.
  apptest::AppResult r = RunEvalChain("run --protocol robot-chain --bench " + (kBenches / "needle-sim.json").string() +
                                 " --run-dir " + (dir / "run").string() + " -o " + (dir / "e.json").string(),
                             dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("needle-sim.json"));
  EXPECT_THAT(r.output, HasSubstr("robot_chain"));
  EXPECT_FALSE(fs::exists(dir / "e.json"));
  // A bench that is not there.
  r = RunEvalChain("run --protocol robot-chain --bench " + (dir / "absent.json").string() + " --run-dir " +
              (dir / "run").string() + " -o " + (dir / "e.json").string(),
          dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("absent.json"));
  // An unreadable calibration document.
  r = RunEvalChain("run --protocol robot-chain --bench robot-chain-sim --marker-shape " + (dir / "shape.json").string() +
              " --run-dir " + (dir / "run").string() + " -o " + (dir / "e.json").string(),
          dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--marker-shape " + (dir / "shape.json").string() + ": no such readable file"));
  // A run folder that holds a run, without --resume: nothing touched.
  fs::create_directories(dir / "held");
  std::ofstream(dir / "held" / "run.jsonl") << "{\"type\": \"start\"}\n";
  r = RunEvalChain("run --protocol robot-chain --bench robot-chain-sim --run-dir " + (dir / "held").string() + " -o " +
              (dir / "e.json").string(),
          dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--run-dir " + (dir / "held").string() + ": already holds a run (" +
                                  (dir / "held" / "run.jsonl").string() + "); continue it with --resume, or give a new folder"));
  EXPECT_EQ(apptest::Slurp(dir / "held" / "run.jsonl"), "{\"type\": \"start\"}\n");
  // --resume of a folder that holds no run (a mistyped --run-dir), and a
  // --run-dir that is a file: refused by name, nothing created.
  r = RunEvalChain("run --protocol robot-chain --bench robot-chain-sim --resume --run-dir " + (dir / "helt").string() +
              " -o " + (dir / "e.json").string(),
          dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--run-dir " + (dir / "helt").string() + ": holds no run to resume"));
  EXPECT_THAT(r.output, HasSubstr("start a new run there instead (without --resume)"));
  EXPECT_FALSE(fs::exists(dir / "helt"));
  r = RunEvalChain("run --protocol robot-chain --bench robot-chain-sim --run-dir " + (dir / "held" / "run.jsonl").string() +
              " -o " + (dir / "e.json").string(),
          dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr((dir / "held" / "run.jsonl").string() + ": is a file, not a run folder; give a folder"));
  // A bad --set.
  r = RunEvalChain("run --protocol robot-chain --bench robot-chain-sim --run-dir " + (dir / "run").string() + " -o " +
              (dir / "e.json").string() + " --set poses",
          dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--set poses: give key=value"));
  // A parameter the protocol refuses: named, before anything runs.
  r = RunEvalChain("run --protocol robot-chain --bench robot-chain-sim --run-dir " + (dir / "run").string() + " -o " +
              (dir / "e.json").string() + " --set poses=2 --set visit_cycles=0",
          dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("2 poses planned"));
  EXPECT_FALSE(fs::exists(dir / "e.json"));
}

// Ctrl-C during a run: aborted at the next checkpoint, exit 130 (as every
// calbench tool, apps/common) saying where, the samples so far kept in
// chain-log.csv and evaluable; --resume then completes the run.
TEST(EvalChainRun, AnInterruptedRunKeepsItsSamplesAndResumes) {
  const fs::path dir = apptest::FreshDir("eval_chain_run", "abort");
  const std::string args = "run --protocol robot-chain --bench robot-chain-sim --run-dir " + (dir / "run").string() +
                           " -o " + (dir / "live.json").string() + kRobotCheap;
  const fs::path out = dir / "out.txt";
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    const std::string cmd = "exec " + kApp + " " + args + " > " + out.string() + " 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Interrupt once a few samples are in.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (apptest::Slurp(out).find("pose 6/48") == std::string::npos && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  kill(child, SIGINT);
  int raw = 0;
  waitpid(child, &raw, 0);
  const std::string output = apptest::Slurp(out);
  ASSERT_TRUE(WIFEXITED(raw)) << output;
  ASSERT_EQ(WEXITSTATUS(raw), 130) << output;
  EXPECT_THAT(output, HasSubstr("eval-chain: interrupted (Ctrl-C) during the robot-chain run, at step "));
  EXPECT_THAT(output, HasSubstr("no evaluation was written"));
  EXPECT_THAT(output, HasSubstr("recorded so far are kept in " + (dir / "run" / "chain-log.csv").string()));
  EXPECT_FALSE(fs::exists(dir / "live.json"));
  const chain::ChainLog kept = chain::ReadChainLog(dir / "run" / "chain-log.csv");
  EXPECT_GE(kept.size(), 1u);
  // Continued: the run completes and is evaluated.
  const apptest::AppResult resumed = RunEvalChain(args + " --resume", dir);
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_THAT(resumed.output, HasSubstr("continuing the robot-chain protocol"));
  EXPECT_GE(chain::ReadChainLog(dir / "run" / "chain-log.csv").size(), kept.size());
  ExpectEvaluateGivesTheRunsFigures("robot-chain", dir);
}

// ---- grid, pivot (the needle bench) ---------------------------------------------------

// The tracker's documents from the needle bench's truth, the intrinsics
// with a stated covariance (1-sigma fx fy 0.5 px, cx cy 0.3 px) so that
// the budget has a camera term.
std::string NeedleCalibrationOptions(const fs::path& dir) {
  Eigen::MatrixXd covariance;
  const LensModel truth = NeedlePaperCamera();
  const LensModel lens = rigs::testing::DrawIntrinsics(truth, Eigen::Vector4d(0.5, 0.5, 0.3, 0.3), 3, &covariance);
  const rigs::ChainCalibrations c = rigs::testing::WriteNeedleCalibrations(
      dir, lens, rigs::testing::TrueMount(rigs::testing::NeedleSimBench()), covariance);
  return " --camera " + c.camera_intrinsics.string() + " --camera-to-transducer " + c.camera_to_transducer.string();
}

void ExpectNeedleRun(const std::string& protocol, const std::string& cheap, const std::string& figure,
                     const std::string& truth_rms) {
  const fs::path dir = apptest::FreshDir("eval_chain_run", protocol);
  const apptest::AppResult r =
      RunEvalChain("run --protocol " + protocol + " --bench needle-sim --run-dir " + (dir / "run").string() + " -o " +
                       (dir / "live.json").string() + NeedleCalibrationOptions(dir / "cal") + cheap,
                   dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("Error budget:"));
  const CalibrationDocument doc = ReadDocument(dir / "live.json");
  const json truth = ReadJsonFile((dir / "run" / "truth.json").string());
  ASSERT_TRUE(truth.contains(truth_rms)) << truth.dump();
  const json& figures = doc.results.at(figure);
  const double rms = figures.contains("rms_mm") ? figures.at("rms_mm").get<double>()
                                                : figures.at("error_mm").at("rms").get<double>();
  ExpectBudget(doc.results.at("error_budget"), rms);
  bool camera_term = false;
  for (const json& t : doc.results.at("error_budget").at("terms"))
    camera_term = camera_term || t.at("source").get<std::string>().find("intrinsics") != std::string::npos;
  EXPECT_TRUE(camera_term) << doc.results.at("error_budget").dump();
  ExpectEvaluateGivesTheRunsFigures(protocol, dir);
}

TEST(EvalChainRun, GridLiveFiguresAreThoseOfItsRecordedLog) {
  ExpectNeedleRun("grid", " --set 'holes=[[1,1],[1,2],[1,3],[2,1],[2,2],[2,3]]'", "grid", "error_rms_mm");
}

TEST(EvalChainRun, PivotLiveFiguresAreThoseOfItsRecordedLog) {
  ExpectNeedleRun("pivot", " --set 'tilts_deg=[8,15]' --set azimuths=3", "pivot", "tip_error_rms_mm");
}

TEST(EvalChainRun, NeedleProtocolsNeedTheTrackersDocuments) {
  const fs::path dir = apptest::FreshDir("eval_chain_run", "needle_bad");
  apptest::AppResult r = RunEvalChain("run --protocol grid --bench needle-sim --run-dir " + (dir / "run").string() +
                                          " -o " + (dir / "e.json").string(),
                                      dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("the grid protocol needs --camera FILE"));
  r = RunEvalChain("run --protocol stage-steps --bench stage-steps-sim --run-dir " + (dir / "run").string() + " -o " +
                       (dir / "e.json").string() + NeedleCalibrationOptions(dir / "cal"),
                   dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("the stage-steps protocol needs --image-to-transducer FILE"));
  EXPECT_FALSE(fs::exists(dir / "run"));
  // A failed run: the insertion slide's E-stop pressed mid-run; exit 3, the
  // holes measured before it kept and evaluable.
  json bench = rigs::testing::NeedleSimBench();
  bench["devices"]["grid_insertion"]["sim"]["estop_after_steps"] = 30000;
  std::ofstream(dir / "estop.json") << bench.dump();
  r = RunEvalChain("run --protocol grid --bench " + (dir / "estop.json").string() + " --run-dir " +
                       (dir / "run").string() + " -o " + (dir / "e.json").string() + NeedleCalibrationOptions(dir / "cal"),
                   dir);
  EXPECT_EQ(r.status, 3) << r.output;
  EXPECT_THAT(r.output, HasSubstr("the grid run failed at step"));
  EXPECT_THAT(r.output, HasSubstr("recorded so far are kept in"));
  EXPECT_FALSE(fs::exists(dir / "e.json"));
  const chain::ChainLog kept = chain::ReadChainLog(dir / "run" / "chain-log.csv");
  EXPECT_GE(kept.size(), 1u);
  EXPECT_LT(kept.size(), 20u);
}

}  // namespace
}  // namespace calbench
