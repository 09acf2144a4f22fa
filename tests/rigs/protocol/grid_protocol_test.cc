// The grid protocol on the simulated needle bench (fixtures/benches/
// needle-sim.json, rendered at one sample per pixel to keep the frames
// cheap), scored against the twin's truth.
#include "rigs/protocol/grid_protocol.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <vector>

#include "libcal/chain/evaluation.h"
#include "rigs/protocol/needle_bench.h"
#include "tests/rigs/protocol/needle_test_bench.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::NeedleRunRequest;
using testing::TempDir;

const json kHoles = {{1, 1}, {1, 2}, {2, 1}, {2, 2}};

using testing::Mean;
using testing::Std;

// A Monte Carlo over 3 runs, each with its own calibration (intrinsics
// drawn from the covariance its document states: fx, fy 2 px, cx, cy 1.5
// px), placement errors and sensor noise:
//  - the evaluated tip RMS (against the holes the checkerboard's pose
//    gives) reproduces the true one (the tracked tips against the TRUE
//    holes) over the Monte Carlo: the means over the runs agree within 2
//    standard errors of the evaluated RMS's spread (a single run differs
//    by its calibration's draw, which moves the located plate and the
//    tracked tips apart: 0.33 against 0.18 mm in one of these runs);
//  - the figures of the live run are those of its chain-log.csv, read back;
//  - the budget's predicted RMS is within 20 % of the measured RMS pooled
//    over the runs.
TEST(GridRun, MonteCarloReproducesTheTrueTipErrorAndTheBudget) {
  TempDir dir;
  testing::NeedleMonteCarloFigures figures;
  for (int run = 0; run < 3; ++run) {
    const testing::NeedleMonteCarloRun mc = testing::NeedleMonteCarloSetUp(dir, run, 100 + run, 1 + run);
    const json parameters = {{"holes", kHoles}, {"placement_seed", 5 + run}};
    const ChainRunResult r =
        RunGridProtocol(NeedleRunRequest(dir, "run" + std::to_string(run), mc.bench, mc.calibrations, parameters));
    ASSERT_EQ(r.run.status, RunStatus::completed) << r.run.message;
    ASSERT_GE(r.log.grid.size(), 3u) << "holes skipped: " << r.log.conditions.dump();
    const chain::ChainEvaluation live = chain::EvaluateChainLog(r.log);
    const chain::ChainLog file = chain::ReadChainLog(r.chain_log_file);
    const chain::ChainEvaluation recorded = chain::EvaluateChainLog(file);
    EXPECT_EQ(live.grid->error.rms, recorded.grid->error.rms);
    EXPECT_EQ(live.grid->error.max, recorded.grid->error.max);
    ASSERT_EQ(file.grid.size(), r.log.grid.size());
    for (std::size_t i = 0; i < file.grid.size(); ++i) EXPECT_EQ(file.grid[i].tip, r.log.grid[i].tip);
    ASSERT_TRUE(r.budget.has_value());
    figures.Add(r.truth.at("error_rms_mm").get<double>(), live.grid->error.rms, *r.budget);
  }
  const std::vector<double>& truth = figures.truth;
  const std::vector<double>& evaluated = figures.evaluated;
  for (std::size_t i = 0; i < truth.size(); ++i)
    std::cout << "grid run " << i << ": true RMS " << truth[i] << " mm, evaluated " << evaluated[i] << " mm, predicted "
              << figures.predicted[i] << " mm\n";
  const double standard_error = Std(evaluated) / std::sqrt(double(evaluated.size()));
  EXPECT_LT(std::abs(Mean(evaluated) - Mean(truth)), 2 * standard_error)
      << "evaluated " << Mean(evaluated) << " mm, true " << Mean(truth) << " mm";
  testing::ExpectTheBudgetPredictsThePooledRms(figures);
}

// A needle the tracker cannot find (here it leaves the image upwards after
// its first band, too few edges) is a named skipped sample, never a number:
// each hole is named in the progress, frames.json and the chain log stays
// without samples, and there are no figures to budget.
TEST(GridRun, ANeedleNotFoundIsASkippedNamedSample) {
  TempDir dir;
  json bench = testing::CheapBench();
  bench["grid"]["needle_azimuth_deg"] = 90;
  bench["grid"]["needle_angle_deg"] = 80;
  const ChainCalibrations cal = testing::WriteNeedleCalibrations(dir / "cal", NeedlePaperCamera(), testing::TrueMount(bench));
  std::vector<std::string> progress;
  const ChainRunResult r = RunGridProtocol(NeedleRunRequest(dir, "run", bench, cal, {{"holes", {{0, 1}, {0, 3}}}}, &progress));
  EXPECT_EQ(r.run.status, RunStatus::completed) << r.run.message;
  EXPECT_TRUE(r.log.grid.empty());
  EXPECT_FALSE(r.budget.has_value());
  ASSERT_EQ(progress.size(), 3u);
  EXPECT_NE(progress[1].find("hole (0, 1): skipped"), std::string::npos) << progress[1];
  EXPECT_NE(progress[2].find("hole (0, 3): skipped"), std::string::npos) << progress[2];
  const json frames = ReadNeedleFrames(dir / "run");
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_FALSE(frames[1]["tracked"]["found"].get<bool>());
  EXPECT_FALSE(frames[1]["tracked"]["reason"].get<std::string>().empty());
  EXPECT_FALSE(fs::exists(r.chain_log_file));
}

// The stated outlier rule: a tip farther from its hole than gross_error_mm
// (here 0.01 mm, so every honest tip is one) is skipped and named.
TEST(GridRun, ATipFartherFromItsHoleThanTheGrossErrorIsSkippedAndNamed) {
  TempDir dir;
  json bench = testing::CheapBench();
  bench["grid"]["gross_error_mm"] = 0.01;
  const ChainCalibrations cal = testing::WriteNeedleCalibrations(dir / "cal", NeedlePaperCamera(), testing::TrueMount(bench));
  std::vector<std::string> progress;
  const ChainRunResult r = RunGridProtocol(NeedleRunRequest(dir, "run", bench, cal, {{"holes", {{1, 2}}}}, &progress));
  EXPECT_EQ(r.run.status, RunStatus::completed) << r.run.message;
  EXPECT_TRUE(r.log.grid.empty());
  ASSERT_EQ(progress.size(), 2u);
  EXPECT_NE(progress[1].find("hole (1, 2): skipped: gross error: the tracked tip is"), std::string::npos) << progress[1];
}

// A run killed before the hole's frame and resumed records the
// tips an uninterrupted run records (the placement and the sensor noise
// are keyed to the step).
TEST(GridRun, ResumeAfterAKillRecordsWhatAnUninterruptedRunRecords) {
  TempDir dir;
  const json bench = testing::CheapBench();
  const ChainCalibrations cal = testing::WriteNeedleCalibrations(dir / "cal", NeedlePaperCamera(), testing::TrueMount(bench));
  const json holes = {{1, 2}};
  const ChainRunResult whole = RunGridProtocol(NeedleRunRequest(dir, "whole", bench, cal, {{"holes", holes}}));
  ASSERT_EQ(whole.run.status, RunStatus::completed) << whole.run.message;
  ChainRunRequest request = NeedleRunRequest(dir, "killed", bench, cal, {{"holes", holes}});
  // Steps: home, lift, plate, then per hole checkpoint, seat, settle, acquire (step 6), lift.
  testing::RunAndKillAt(
      [&](RunControl& control) {
        ChainRunRequest r = request;
        r.control = &control;
        RunGridProtocol(r);
      },
      6);
  request.resume = true;
  const ChainRunResult resumed = RunGridProtocol(request);
  ASSERT_EQ(resumed.run.status, RunStatus::completed) << resumed.run.message;
  ASSERT_EQ(resumed.log.grid.size(), whole.log.grid.size());
  for (std::size_t i = 0; i < whole.log.grid.size(); ++i) {
    EXPECT_EQ(resumed.log.grid[i].row, whole.log.grid[i].row);
    EXPECT_LT((resumed.log.grid[i].tip - whole.log.grid[i].tip).norm(), 1e-9) << "sample " << i;
  }
  EXPECT_LT((resumed.log.T_camera_plate.matrix() - whole.log.T_camera_plate.matrix()).norm(), 1e-12);
}

// The insertion slide stops answering mid-run (its E-stop trips after 30 mm
// of motor steps: homing from 5 mm, the lift, the first hole's seat and
// lift are done, the second hole's seat is not): the run fails naming the
// slide, the plate and the first hole's frame kept, its sample in the
// chain log.
TEST(GridRun, AnInsertionSlideThatStopsAnsweringFailsTheRunNamingItAndKeepsTheSample) {
  TempDir dir;
  json bench = testing::CheapBench();
  bench["devices"]["grid_insertion"]["sim"]["estop_after_steps"] = 400 * 30;
  const ChainCalibrations cal = testing::WriteNeedleCalibrations(dir / "cal", NeedlePaperCamera(), testing::TrueMount(bench));
  const ChainRunResult r = RunGridProtocol(NeedleRunRequest(dir, "run", bench, cal, {{"holes", {{1, 1}, {1, 2}}}}));
  EXPECT_EQ(r.run.status, RunStatus::failed);
  EXPECT_NE(r.run.message.find("grid_insertion"), std::string::npos) << r.run.message;
  EXPECT_NE(r.run.message.find("E-stop"), std::string::npos) << r.run.message;
  const json frames = ReadNeedleFrames(dir / "run");
  ASSERT_EQ(frames.size(), 2u) << frames.dump();
  EXPECT_EQ(frames[0]["kind"], "plate");
  EXPECT_EQ(frames[1]["row"], 1);
  EXPECT_EQ(frames[1]["col"], 1);
  ASSERT_TRUE(frames[1]["tracked"]["found"].get<bool>()) << frames[1]["tracked"].dump();
  const chain::ChainLog log = chain::ReadChainLog(r.chain_log_file);
  ASSERT_EQ(log.grid.size(), 1u);
  EXPECT_EQ(log.grid[0].tip, Vec3Of(frames[1]["tracked"]["tip"]));
}

std::string BenchErrorOf(const json& bench, const json& parameters = json::object()) {
  return testing::NeedleRefusalOf(RunGridProtocol, bench, parameters);
}

// Refused before anything moves, naming the file and path.
TEST(GridRun, BadBenchesAndParametersAreNamedBeforeAnythingMoves) {
  json bench = testing::NeedleSimBench();
  bench.erase("grid");
  EXPECT_NE(BenchErrorOf(bench).find("grid"), std::string::npos) << BenchErrorOf(bench);
  EXPECT_NE(BenchErrorOf(bench).find("bench: "), std::string::npos) << BenchErrorOf(bench);
  bench = testing::NeedleSimBench();
  bench["grid"]["insertion_axis"] = "no_such_slide";
  EXPECT_NE(BenchErrorOf(bench).find("no_such_slide"), std::string::npos) << BenchErrorOf(bench);
  EXPECT_NE(BenchErrorOf(bench).find("/grid/insertion_axis"), std::string::npos) << BenchErrorOf(bench);
  EXPECT_NE(BenchErrorOf(bench).find("name one of its linear_axis devices: grid_insertion"), std::string::npos)
      << BenchErrorOf(bench);
  bench["grid"]["insertion_axis"] = "pivot_tilt";  // a rotary axis
  EXPECT_NE(BenchErrorOf(bench).find("\"pivot_tilt\" is not a linear_axis"), std::string::npos) << BenchErrorOf(bench);
  // A fixture id that is not there: the grids that are, to choose from.
  bench = testing::NeedleSimBench();
  bench["grid"]["device"] = "grid-9x9";
  EXPECT_NE(BenchErrorOf(bench).find("grid-9x9.json"), std::string::npos) << BenchErrorOf(bench);
  EXPECT_NE(BenchErrorOf(bench).find("/grid/device"), std::string::npos) << BenchErrorOf(bench);
  EXPECT_NE(BenchErrorOf(bench).find("name one of the needle-grid fixtures there: grid-4x5-10mm"), std::string::npos)
      << BenchErrorOf(bench);
  // A fixture of another kind (a stepper driver's): named, with the kind
  // expected.
  bench["grid"]["device"] = "drv8825";
  EXPECT_NE(BenchErrorOf(bench).find("drv8825.json"), std::string::npos) << BenchErrorOf(bench);
  EXPECT_NE(BenchErrorOf(bench).find("needle-grid"), std::string::npos) << BenchErrorOf(bench);
  bench = testing::NeedleSimBench();
  EXPECT_NE(BenchErrorOf(bench, {{"holes", {{4, 0}}}}).find("hole (4, 0) is outside the 4 x 5 grid"), std::string::npos)
      << BenchErrorOf(bench, {{"holes", {{4, 0}}}});
  EXPECT_NE(BenchErrorOf(bench, {{"placment_sigma_mm", 0}}).find("placment_sigma_mm"), std::string::npos);
}

}  // namespace
}  // namespace calbench::rigs
