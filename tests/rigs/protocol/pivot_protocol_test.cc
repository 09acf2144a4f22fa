// The pivot protocol on the simulated needle bench (fixtures/benches/
// needle-sim.json, rendered at one sample per pixel to keep the frames
// cheap), scored against the twin's truth.
#include "rigs/protocol/pivot_protocol.h"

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

using nlohmann::json;
using testing::NeedleRunRequest;
using testing::TempDir;

// Two tilts x 4 azimuths: 8 frames, rotations about two axes, the needles
// ~13 deg RMS about their mean (the paper's 14.8 deg). The extraction
// misses a frame or two of 8 (named, skipped); the pivot needs 5.
const json kFrames = {{"tilts_deg", {8, 15}}, {"azimuths", 4}, {"azimuth_span_deg", 300}};

using testing::Mean;
using testing::Std;

// A Monte Carlo over 3 runs, each with its own calibration (intrinsics
// drawn from the covariance its document states), tip play and sensor
// noise:
//  - the pivot's RMS residual reproduces what the twin knows of the
//    tracker's tip error that a pivot can see, its scatter about its mean
//    over the frames (the mean, common to all frames -- the drawn
//    intrinsics' bias --, moves the pivot instead), within the Monte-Carlo
//    spread of the pivot RMS over the runs (2 sigma, + 0.02 mm: the
//    needle's roll is not observed, so each frame's pose completes it
//    (NeedlePoseFromTip) and the fitted tip's small offset across the
//    needle, ~0.05 mm, turns with it: a scatter of the pose method's own);
//  - the figures of the live run are those of its chain-log.csv, read back;
//  - the budget's predicted RMS (each source propagated to the fit's
//    residuals) is within 20 % of the measured RMS pooled over the runs.
TEST(PivotRun, MonteCarloReproducesTheTrueTipErrorAndTheBudget) {
  TempDir dir;
  testing::NeedleMonteCarloFigures figures;
  for (int run = 0; run < 3; ++run) {
    const testing::NeedleMonteCarloRun mc = testing::NeedleMonteCarloSetUp(dir, run, 200 + run, 11 + run);
    json p = kFrames;
    p["wobble_seed"] = 7 + run;
    const ChainRunResult r =
        RunPivotProtocol(NeedleRunRequest(dir, "run" + std::to_string(run), mc.bench, mc.calibrations, p));
    ASSERT_EQ(r.run.status, RunStatus::completed) << r.run.message;
    ASSERT_GE(r.log.pivot.size(), std::size_t(chain::kMinPivotPoses)) << r.log.conditions.dump();
    const chain::ChainEvaluation live = chain::EvaluateChainLog(r.log);
    const chain::ChainEvaluation recorded = chain::EvaluateChainLog(chain::ReadChainLog(r.chain_log_file));
    EXPECT_EQ(live.pivot->rms, recorded.pivot->rms);
    EXPECT_EQ(live.pivot->line_rms, recorded.pivot->line_rms);
    EXPECT_EQ(live.pivot->pivot_in_tracker, recorded.pivot->pivot_in_tracker);
    ASSERT_TRUE(r.budget.has_value());
    figures.Add(r.truth.at("tip_error_scatter_rms_mm").get<double>(), live.pivot->rms, *r.budget);
  }
  const std::vector<double>& truth = figures.truth;
  const std::vector<double>& evaluated = figures.evaluated;
  const double spread = Std(evaluated);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    std::cout << "pivot run " << i << ": true tip-error scatter " << truth[i] << " mm, pivot RMS " << evaluated[i]
              << " mm, predicted " << figures.predicted[i] << " mm\n";
    EXPECT_LT(std::abs(evaluated[i] - truth[i]), 2 * spread + 0.02) << "run " << i << ", spread " << spread;
  }
  testing::ExpectTheBudgetPredictsThePooledRms(figures);
}

// Noise off (no sensor noise, no tip play; the axes' backlash and jitter
// stay, they only turn the needle): the pivot least squares on the live
// run recovers the true pivot to the tracker's accuracy: within 3 x the
// tracker's true tip RMS over the tilt (rad), by both methods (the axes
// are near parallel: the pivot along their mean direction is fixed only
// through the tilt, a dilution of 1 / tilt).
TEST(PivotRun, NoiseOffRecoversTheTruePivotToTheTrackersAccuracy) {
  TempDir dir;
  const json bench = testing::CheapBench();
  const ChainCalibrations cal = testing::WriteNeedleCalibrations(dir / "cal", NeedlePaperCamera(), testing::TrueMount(bench));
  json p = kFrames;
  p["sensor_noise"] = false;
  p["tip_wobble_mm"] = 0;
  const ChainRunResult r = RunPivotProtocol(NeedleRunRequest(dir, "run", bench, cal, p));
  ASSERT_EQ(r.run.status, RunStatus::completed) << r.run.message;
  ASSERT_GE(r.log.pivot.size(), std::size_t(chain::kMinPivotPoses)) << r.log.conditions.dump();
  const chain::ChainEvaluation e = chain::EvaluateChainLog(r.log);
  const Eigen::Vector3d truth = Vec3Of(r.truth.at("pivot"));
  const double accuracy = r.truth.at("tip_error_rms_mm").get<double>();
  std::cout << "noise off: tracker tip RMS " << accuracy << " mm, pivot error " << (e.pivot->pivot_in_tracker - truth).norm()
            << " mm (line method " << (e.pivot->line_pivot - truth).norm() << " mm)\n";
  EXPECT_LT(accuracy, 0.2);
  EXPECT_LT((e.pivot->pivot_in_tracker - truth).norm(), 3 * accuracy / e.pivot->tilt_rms_rad);
  EXPECT_GT(e.pivot->tilt_rms_rad, 0.15);
  EXPECT_LT((e.pivot->line_pivot - truth).norm(), 3 * accuracy / e.pivot->tilt_rms_rad);
}

std::string ErrorOf(const json& bench) { return testing::NeedleRefusalOf(RunPivotProtocol, bench); }

// Devices the section names but the bench does not have (or of the wrong
// type), and a bench without the section, are named before anything moves.
TEST(PivotRun, MissingSectionAndDevicesAreNamed) {
  json bench = testing::NeedleSimBench();
  bench.erase("pivot");
  EXPECT_NE(ErrorOf(bench).find("pivot"), std::string::npos) << ErrorOf(bench);
  bench = testing::NeedleSimBench();
  bench["pivot"]["tilt_axis"] = "cradle";
  EXPECT_NE(ErrorOf(bench).find("/pivot/tilt_axis"), std::string::npos) << ErrorOf(bench);
  EXPECT_NE(ErrorOf(bench).find("\"cradle\" is not a simulated rotary_axis"), std::string::npos) << ErrorOf(bench);
  EXPECT_NE(ErrorOf(bench).find("name one of its simulated rotary_axis devices: pivot_azimuth, pivot_tilt"),
            std::string::npos)
      << ErrorOf(bench);
  bench = testing::NeedleSimBench();
  bench["pivot"]["azimuth_axis"] = "grid_insertion";  // a linear axis
  EXPECT_NE(ErrorOf(bench).find("/pivot/azimuth_axis"), std::string::npos) << ErrorOf(bench);
  bench = testing::NeedleSimBench();
  bench["pivot"]["acquisition"]["tilts"] = {8};
  EXPECT_NE(ErrorOf(bench).find("/pivot/acquisition/tilts"), std::string::npos) << ErrorOf(bench);
}

// The tilt cradle stops answering while it homes (its E-stop trips after
// 100 motor steps, 0.04 rad, of the 0.2 rad to its home switch): the run
// fails naming the cradle and the reason, before any frame.
TEST(PivotRun, ATiltAxisThatStopsAnsweringFailsTheRunNamingIt) {
  TempDir dir;
  json bench = testing::CheapBench();
  bench["devices"]["pivot_tilt"]["sim"]["estop_after_steps"] = 100;
  const ChainCalibrations cal = testing::WriteNeedleCalibrations(dir / "cal", NeedlePaperCamera(), testing::TrueMount(bench));
  const ChainRunResult r = RunPivotProtocol(NeedleRunRequest(dir, "run", bench, cal, kFrames));
  EXPECT_EQ(r.run.status, RunStatus::failed);
  EXPECT_NE(r.run.message.find("pivot_tilt"), std::string::npos) << r.run.message;
  EXPECT_NE(r.run.message.find("E-stop"), std::string::npos) << r.run.message;
  EXPECT_TRUE(ReadNeedleFrames(dir / "run").empty());
  EXPECT_TRUE(r.log.pivot.empty());
}

}  // namespace
}  // namespace calbench::rigs
