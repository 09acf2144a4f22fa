// The stage-steps protocol (the needle paper's water-bath test) on the
// simulated bench: its figures against the simulation's truth, the live run
// against its recorded log, resume after a kill, the error budget against
// the Monte Carlo over calibrations, and bad input named.
#include "rigs/protocol/stage_steps_protocol.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "libcal/camera/lens_model.h"
#include "libcal/chain/evaluation.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"
#include "libcal/io/json_geometry.h"
#include "libcal/io/provenance.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/wedge_protocol.h"
#include "rigs/tracking/needle_calibration.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::AllOf;
using ::testing::HasSubstr;

json ShippedBench() { return ShippedBenchJson("stage-steps-sim"); }

// Six points (three lateral positions 2 mm apart at each depth, where the
// extraction finds the needle in most frames) and a cheaper camera render
// (one ray per pixel): what the tests can afford.
json SmallBench(unsigned seed = 0) {
  json b = ShippedBench();
  b["stage_steps"]["acquisition"]["lateral_positions"] = 3;
  b["stage_steps"]["acquisition"]["lateral_step_mm"] = 2;
  b["needle_camera"]["render"]["samples_per_axis"] = std::getenv("SPA") ? std::atoi(std::getenv("SPA")) : 1;
  if (std::getenv("NOCLUTTER")) b["needle_camera"].erase("clutter");
  if (std::getenv("MPD")) b["needle_camera"]["tracker"]["min_peak_distance_px"] = std::atof(std::getenv("MPD"));
  if (seed > 0) {  // every simulated noise drawn anew
    b["needle_camera"]["render"]["seed"] = 100 + seed;
    b["stage_steps"]["medium"]["seed"] = 200 + seed;
    b["stage_steps"]["needle"]["echo"]["seed"] = 300 + seed;
    b["devices"]["lateral_stage"]["sim"]["seed"] = 400 + seed;
    b["devices"]["depth_stage"]["sim"]["seed"] = 500 + seed;
  }
  return b;
}

fs::path WriteBench(const fs::path& dir, const json& bench) { return WriteJson(dir / "bench.json", bench); }

RigidTransform TrueMount(const json& bench) { return ReadRigidTransform(JsonNode(bench["needle_camera"]["T_transducer_camera"], "bench")); }

const ImagingTruth& TrueImaging(const json& bench) {
  static std::shared_ptr<BModeTwin> twin;
  twin = ReadBModeTwinSection(JsonNode(bench["stage_steps"], "bench"));
  return twin->truth();
}

// The calibrations' 1 sigma errors of the Monte Carlo (each document states
// its covariance): intrinsics fx, fy, cx, cy in px; the two transforms'
// rotation (rad) and translation (mm), per axis.
struct CalibrationSigmas {
  Eigen::Vector4d intrinsics{2.0, 2.0, 1.5, 1.5};
  double c2t_rotation = 0.5e-3, c2t_translation = 0.08;
  double i2t_rotation = 1.0e-3, i2t_translation = 0.08;
};

Eigen::Matrix<double, 6, 6> TwistCovariance(double rotation, double translation) {
  Eigen::Matrix<double, 6, 1> d;
  d << Eigen::Vector3d::Constant(rotation * rotation), Eigen::Vector3d::Constant(translation * translation);
  return d.asDiagonal();
}

Provenance TestProvenance() {
  ProvenanceRequest req;
  req.tool = "stage-steps-test";
  return MakeProvenance(req);
}

// The three documents the tracker loads, as the session's camera, mirror
// and wedge stages would write them: the truth, or (seed > 0) the truth
// moved by a draw from the covariance each document states.
ChainCalibrations WriteCalibrations(const fs::path& dir, const json& bench, unsigned seed,
                                    const CalibrationSigmas& sigma = {}) {
  fs::create_directories(dir);
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const auto draw = [&](double s) { return seed > 0 ? s * g(rng) : 0.0; };
  const auto twist = [&](double r, double t) {
    Eigen::Matrix<double, 6, 1> xi;
    for (int i = 0; i < 3; ++i) xi[i] = draw(r);
    for (int i = 3; i < 6; ++i) xi[i] = draw(t);
    return RigidTransform::Exp(xi);
  };

  const LensModel truth = NeedlePaperCamera();
  std::vector<double> v = truth.intrinsics();
  Eigen::MatrixXd intrinsics_cov = Eigen::MatrixXd::Zero(long(v.size()), long(v.size()));
  for (int i = 0; i < 4; ++i) {
    v[std::size_t(i)] += draw(sigma.intrinsics[i]);
    intrinsics_cov(i, i) = sigma.intrinsics[i] * sigma.intrinsics[i];
  }
  const CameraRecord camera{"camera", "camera", truth.name(), v, {truth.imager().width, truth.imager().height},
                            intrinsics_cov, 0.1};
  ChainCalibrations c;
  c.camera_intrinsics = dir / "camera.json";
  c.camera_to_transducer = dir / "camera-to-transducer.json";
  c.image_to_transducer = dir / "image-to-transducer.json";

  CalibrationDocument cam;
  cam.kind = DocumentKind::kCameraIntrinsics;
  cam.frames = {{"camera", "needle camera"}};
  cam.cameras = {camera};
  cam.provenance = TestProvenance();
  WriteDocument(c.camera_intrinsics, cam, {.force = true});

  CalibrationDocument c2t;
  c2t.kind = DocumentKind::kCameraToTransducer;
  c2t.frames = {{"camera", "needle camera"}, {"transducer", "transducer"}};
  c2t.transforms.push_back({"T_transducer_camera", "transducer", "camera",
                            twist(sigma.c2t_rotation, sigma.c2t_translation) * TrueMount(bench),
                            TransformCovariance{TwistCovariance(sigma.c2t_rotation, sigma.c2t_translation),
                                                PerturbationSide::kLeft}});
  c2t.cameras = {camera};
  c2t.provenance = TestProvenance();
  WriteDocument(c.camera_to_transducer, c2t, {.force = true});

  const ImagingTruth& imaging = TrueImaging(bench);
  CalibrationDocument i2t;
  i2t.kind = DocumentKind::kImageToTransducer;
  i2t.frames = {{"transducer", "transducer"}, {"image", "B-mode image"}};
  i2t.transforms.push_back({"T_transducer_image", "transducer", "image",
                            twist(sigma.i2t_rotation, sigma.i2t_translation) * imaging.T_transducer_image,
                            TransformCovariance{TwistCovariance(sigma.i2t_rotation, sigma.i2t_translation),
                                                PerturbationSide::kLeft}});
  i2t.results["pixel_spacing_mm"] = {{"u", imaging.pixel_spacing_mm.x()}, {"v", imaging.pixel_spacing_mm.y()}};
  i2t.results["pixel_spacing_sigma_mm"] = {{"u", 0.0}, {"v", 0.0}};
  i2t.provenance = TestProvenance();
  WriteDocument(c.image_to_transducer, i2t, {.force = true});
  return c;
}

ChainRunRequest Request(const fs::path& bench_file, const fs::path& run, const ChainCalibrations& c, bool resume = false) {
  ChainRunRequest r;
  r.bench_file = bench_file;
  r.fixtures_root = CALBENCH_FIXTURES_DIR;
  r.run_dir = run;
  r.resume = resume;
  r.calibrations = c;
  r.operator_name = "tester";
  return r;
}

json Frames(const fs::path& run) { return ReadJsonFile((run / "frames.json").string()); }

// Every figure of a live run is that of its chain-log.csv read back as a
// recorded log, every sample's error is the one the simulation's truth
// gives (tracker error minus segmentation error), and the true crossing
// moves with the stages as the bench says.
void ExpectLiveRunIsItsLogAndItsTruth(const ChainRunResult& r, const fs::path& run) {
  const chain::ChainLog recorded = chain::ReadChainLog(r.chain_log_file);
  const chain::ChainEvaluation live = chain::EvaluateChainLog(r.log), again = chain::EvaluateChainLog(recorded);
  ASSERT_TRUE(live.stage && again.stage);
  EXPECT_EQ(live.stage->errors, again.stage->errors);
  EXPECT_EQ(live.stage->error.mean, again.stage->error.mean);
  EXPECT_EQ(live.stage->error.std, again.stage->error.std);
  ASSERT_TRUE(r.budget);
  EXPECT_EQ(r.budget->measured_rms_mm, again.stage->error.rms);
  const json frames = Frames(run);
  std::size_t complete = 0;
  for (const json& f : frames) {
    const Eigen::Vector2d c(f["truth"]["crossing_mm"][0].get<double>(), f["truth"]["crossing_mm"][1].get<double>());
    // The depth stage's two positions put the crossing at ~10 and ~20 mm;
    // the stages' directions are the transducer's axes, the image's within
    // 1.2 deg, so the needle's 40 deg slope in the plane moves it by < 0.7 mm.
    EXPECT_NEAR(c.y(), f["series"] == 0 ? 10 : 20, 0.7) << f.dump();
    EXPECT_NEAR(f["truth"]["tilt_deg"].get<double>(), 50, 1.5);
    EXPECT_TRUE(fs::exists(run / f.at("camera_image").get<std::string>()));
    EXPECT_TRUE(fs::exists(run / f.at("bmode_image").get<std::string>()));
    if (f.at("status") != "complete") {
      EXPECT_FALSE(f.at("reason").get<std::string>().empty());
      continue;
    }
    ASSERT_LT(complete, recorded.size());
    EXPECT_NEAR(again.stage->errors[complete], f.at("error_mm").get<double>(), 1e-9);
    EXPECT_NEAR(again.stage->errors[complete], r.truth["samples"][complete]["error_mm"].get<double>(), 1e-9);
    EXPECT_EQ(recorded.stage[complete].stage_mm, f.at("lateral_commanded").get<double>());
    ++complete;
  }
  EXPECT_EQ(complete, recorded.size());
}

// A Monte Carlo over calibrations (each document's transform moved by a
// draw from the covariance it states, the intrinsics likewise) and over
// the twins' noise: the protocol's RMS error reproduces the one the truth
// knows, and the error budget predicts it.
TEST(StageSteps, MonteCarloReproducesTheTrueErrorAndTheBudgetPredictsIt) {
  TempDir dir;
  const int seeds = 4;
  std::vector<double> measured, known, predicted;
  for (int seed = 1; seed <= seeds; ++seed) {
    const json bench = SmallBench(unsigned(seed));
    const fs::path d = dir / ("seed" + std::to_string(seed));
    fs::create_directories(d);
    const ChainCalibrations cal = WriteCalibrations(d / "cal", bench, unsigned(seed));
    std::vector<std::string> progress;
    ChainRunRequest req = Request(WriteBench(d, bench), d / "run", cal);
    req.progress = [&](const std::string& line) { progress.push_back(line); };
    const ChainRunResult r = RunStageStepsProtocol(req);
    ASSERT_EQ(r.run.status, RunStatus::completed) << r.run.message;
    ASSERT_GE(r.log.size(), 3u) << r.run.message;
    ASSERT_EQ(progress.size(), 7u);  // the run, then each sample
    EXPECT_THAT(progress[0], HasSubstr("stage-steps: 6 points"));
    EXPECT_THAT(progress[1], HasSubstr("sample 1/6: "));
    ExpectLiveRunIsItsLogAndItsTruth(r, d / "run");
    // The truth's two independent errors, combined as independent.
    const double track = r.truth["tracker_error_rms_mm"].get<double>();
    const double seg = r.truth["segmentation_error_rms_mm"].get<double>();
    measured.push_back(r.budget->measured_rms_mm);
    known.push_back(std::hypot(track, seg));
    predicted.push_back(r.budget->predicted_rms_mm);
    std::printf("seed %d: %zu samples, error RMS %.3f mm; truth: tracker %.3f, segmentation %.3f mm; budget %.3f mm\n",
                seed, r.log.size(), measured.back(), track, seg, predicted.back());
  }
  const auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s / double(v.size());
  };
  const auto rms = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x * x;
    return std::sqrt(s / double(v.size()));
  };
  double var = 0;
  for (double x : measured) var += std::pow(x - mean(measured), 2);
  const double spread = std::sqrt(var / (seeds - 1));
  std::printf("error RMS over %d runs: %.3f +- %.3f mm (spread between runs); the truth's %.3f; the budget's %.3f\n",
              seeds, mean(measured), spread, mean(known), rms(predicted));
  // The protocol measures the tracker's error combined with the
  // segmentation's: their RMS from the truth, within the runs' spread.
  EXPECT_NEAR(mean(measured), mean(known), spread);
  // The budget (first order, every calibration's covariance, the edge
  // points' repeatability and the segmentation's noise) within 20 % of the
  // measured RMS over the runs.
  EXPECT_NEAR(rms(predicted), rms(measured), 0.2 * rms(measured));
}

json WithoutTimes(json frames) {
  for (json& f : frames) f.erase("time_s");
  return frames;
}

// Killed in point 0's settle, then in point 2's acquisition, after two
// logged samples: the resumed process's bench clock starts again (homing,
// the moves back and a 5 s settle: ~25 s), below the last sample's time
// (~30 s); the run's times go on from it (a chain log's times increase).
TEST(StageSteps, ResumeAfterAKillGivesTheFiguresOfAnUninterruptedRun) {
  TempDir dir;
  json bench = SmallBench();
  // The rays unprojected on a 4 px lattice (the lens is smooth): each of the
  // four processes sets its camera up in 1/16 of the time.
  bench["needle_camera"]["render"]["ray_lattice_step_px"] = 4;
  const fs::path file = WriteBench(dir / "", bench);
  const ChainCalibrations cal = WriteCalibrations(dir / "cal", bench, 0);
  const json three_points = {{"lateral_positions", 3}, {"lateral_step_mm", 2}, {"depths", {50}}, {"dwell_s", 5}};
  ChainRunRequest a = Request(file, dir / "a", cal);
  a.parameters = three_points;
  const ChainRunResult whole = RunStageStepsProtocol(a);
  // Steps: 0, 1 home, 2 depth move, then per point move, settle, acquire,
  // checkpoint (3 + 4 i).
  ChainRunRequest b = Request(file, dir / "b", cal);
  b.parameters = three_points;
  RunAndKillAt([&](RunControl& c) { b.control = &c; RunStageStepsProtocol(b); }, 4);
  b.resume = true;
  RunAndKillAt([&](RunControl& c) { b.control = &c; RunStageStepsProtocol(b); }, 13);
  b.control = nullptr;
  const ChainRunResult resumed = RunStageStepsProtocol(b);
  const json times = Frames(dir / "b");
  ASSERT_EQ(times.size(), 3u);
  for (std::size_t i = 1; i < times.size(); ++i)
    EXPECT_GT(times[i]["time_s"].get<double>(), times[i - 1]["time_s"].get<double>()) << "sample " << i;
  EXPECT_EQ(resumed.run.status, whole.run.status) << resumed.run.message;
  EXPECT_EQ(resumed.run.message, whole.run.message);
  // Each point acquired once, to the same numbers (the twins' noise is
  // keyed to the step); only the clock differs.
  EXPECT_EQ(WithoutTimes(Frames(dir / "b")), WithoutTimes(Frames(dir / "a")));
  const chain::ChainLog x = chain::ReadChainLog(whole.chain_log_file), y = chain::ReadChainLog(resumed.chain_log_file);
  ASSERT_EQ(x.size(), y.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(x.stage[i].needle_point, y.stage[i].needle_point);
    EXPECT_EQ(x.stage[i].segmented, y.stage[i].segmented);
  }
  ASSERT_EQ(whole.budget.has_value(), resumed.budget.has_value());
  if (whole.budget) {
    EXPECT_EQ(whole.budget->measured_rms_mm, resumed.budget->measured_rms_mm);
    EXPECT_EQ(whole.budget->predicted_rms_mm, resumed.budget->predicted_rms_mm);
  }
}

TEST(StageSteps, SamplesWithoutEchoOrNeedleAreNamedAndLeftOut) {
  TempDir dir;
  json bench = SmallBench();
  bench["stage_steps"]["sim"]["echo_missing_at"] = {0};
  bench["stage_steps"]["sim"]["camera_blocked_at"] = {1};
  const ChainCalibrations cal = WriteCalibrations(dir / "cal", bench, 0);
  ChainRunRequest req = Request(WriteBench(dir / "", bench), dir / "run", cal);
  req.parameters = {{"lateral_positions", 2}, {"lateral_step_mm", 2}, {"depths", {50}}};
  const ChainRunResult r = RunStageStepsProtocol(req);
  const json frames = Frames(dir / "run");
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0]["status"], "refused");
  EXPECT_THAT(frames[0]["reason"].get<std::string>(), HasSubstr("ultrasound: no needle echo found"));
  EXPECT_EQ(frames[1]["status"], "refused");
  EXPECT_THAT(frames[1]["reason"].get<std::string>(), HasSubstr("camera: "));
  // Too few samples left to evaluate: the run fails, naming each one.
  EXPECT_EQ(r.run.status, RunStatus::failed);
  EXPECT_THAT(r.run.message, AllOf(HasSubstr("only 0 of 2 samples are complete"),
                                   HasSubstr("sample 0: ultrasound: no needle echo found"), HasSubstr("sample 1: camera")));
  // Never in the chain log: it holds only complete samples (none: no log).
  EXPECT_EQ(r.log.size(), 0u);
  EXPECT_FALSE(fs::exists(r.chain_log_file));
  EXPECT_FALSE(r.budget);
}

TEST(StageSteps, StageThatStopsAnsweringFailsTheRunNamingItAndKeepsTheSamples) {
  TempDir dir;
  json bench = SmallBench();
  // The depth stage's E-stop trips 110 mm of motor steps after power-up:
  // homing from 50 mm (~55 mm of seek, back-off and approach) and the move
  // to the first depth (50 mm) are done, the move to the second is not.
  bench["devices"]["depth_stage"]["sim"]["estop_after_steps"] = 400 * 110;
  const ChainCalibrations cal = WriteCalibrations(dir / "cal", bench, 0);
  ChainRunRequest req = Request(WriteBench(dir / "", bench), dir / "run", cal);
  req.parameters = {{"lateral_positions", 1}, {"depths", {50, 60}}};
  const ChainRunResult r = RunStageStepsProtocol(req);
  EXPECT_EQ(r.run.status, RunStatus::failed);
  EXPECT_THAT(r.run.message, HasSubstr("depth_stage"));
  ASSERT_TRUE(fs::exists(dir / "run" / "frames.json")) << r.run.message;
  const json frames = Frames(dir / "run");
  EXPECT_EQ(frames.size(), 1u);
}

TEST(StageSteps, MissingOrWrongInputIsRefusedBeforeAnythingMoves) {
  TempDir dir;
  const json bench = SmallBench();
  const fs::path file = WriteBench(dir / "", bench);
  ChainCalibrations cal = WriteCalibrations(dir / "cal", bench, 0);
  ChainCalibrations no_i2t = cal;
  no_i2t.image_to_transducer.clear();
  EXPECT_THAT([&] { RunStageStepsProtocol(Request(file, dir / "run", no_i2t)); },
              ::testing::ThrowsMessage<track_needle::CalibrationRefused>(HasSubstr("image-to-transducer")));
  ChainCalibrations swapped = cal;
  swapped.image_to_transducer = cal.camera_to_transducer;
  EXPECT_THROW(RunStageStepsProtocol(Request(file, dir / "run", swapped)), track_needle::CalibrationRefused);
  EXPECT_FALSE(fs::exists(dir / "run" / "run.jsonl"));
  ChainRunRequest outside = Request(file, dir / "run", cal);
  outside.parameters = {{"lateral_first", 95}, {"lateral_positions", 4}};  // 95 .. 101 mm: beyond the soft limit 99
  EXPECT_THAT([&] { RunStageStepsProtocol(outside); }, ::testing::ThrowsMessage<ProtocolError>(HasSubstr("lateral_stage")));
  ChainRunRequest unknown = Request(file, dir / "run2", cal);
  unknown.parameters = {{"lateral_steps", 4}};
  EXPECT_THAT([&] { RunStageStepsProtocol(unknown); }, ::testing::ThrowsMessage<BenchError>(HasSubstr("lateral_steps")));
  json bad = bench;
  bad["stage_steps"]["depth_stage"] = "z_stage";
  EXPECT_THAT([&] { RunStageStepsProtocol(Request(WriteBench(dir / "", bad), dir / "run3", cal)); },
              ::testing::ThrowsMessage<BenchError>(AllOf(HasSubstr("/stage_steps/depth_stage"), HasSubstr("z_stage"),
                                                         HasSubstr("name one of its simulated linear_axis devices: "
                                                                   "depth_stage, lateral_stage"))));
}

// The shipped bench as it is (26 points, the full render, exact
// calibrations): ~40 s, so not in the suite; run it with
// --gtest_also_run_disabled_tests for the README's figures.
TEST(StageSteps, DISABLED_ShippedBenchRunsThe26Points) {
  TempDir dir;
  const json bench = ShippedBench();
  const ChainCalibrations cal = WriteCalibrations(dir / "cal", bench, 0);
  const ChainRunResult r = RunStageStepsProtocol(Request(WriteBench(dir / "", bench), dir / "run", cal));
  ASSERT_EQ(r.run.status, RunStatus::completed) << r.run.message;
  std::printf("%zu of 26 samples: %s\n", r.log.size(), r.run.message.c_str());
  ASSERT_TRUE(r.budget);
  const chain::ChainEvaluation e = chain::EvaluateChainLog(r.log);
  std::printf("error %.3f +- %.3f mm (RMS %.3f, max %.3f); truth: tracker %.3f, segmentation %.3f mm RMS; budget %.3f mm\n",
              e.stage->error.mean, e.stage->error.std, e.stage->error.rms, e.stage->error.max,
              r.truth["tracker_error_rms_mm"].get<double>(), r.truth["segmentation_error_rms_mm"].get<double>(),
              r.budget->predicted_rms_mm);
  ExpectLiveRunIsItsLogAndItsTruth(r, dir / "run");
  EXPECT_GE(r.log.size(), 10u);
  EXPECT_LT(e.stage->error.max, 2.0);  // no gross tracker failure let through
}

}  // namespace
}  // namespace calbench::rigs::testing
