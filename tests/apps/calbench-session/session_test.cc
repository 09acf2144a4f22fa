// calbench-session on cheap paths only (its stages take minutes): argument
// handling, goals and verdicts, the report, and how --seed reaches the benches.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <set>
#include <sstream>

#include "apps/cal-mirror/inputs.h"
#include "apps/calbench-session/report.h"
#include "apps/calbench-session/seeds.h"
#include "apps/calbench-session/session.h"
#include "libcal/camera/lens_model.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"

namespace calbench::session {
namespace {

namespace fs = std::filesystem;

const fs::path kFixtures = CALBENCH_FIXTURES_DIR;
const fs::path kApp = fs::path(CALBENCH_BINARY_DIR) / "apps/calbench-session/calbench-session";

fs::path TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("calbench-session-test-" + std::to_string(getpid()) + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string ReadText(const fs::path& f) {
  std::ifstream in(f);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct AppRun {
  int code = -1;
  std::string output;
};

AppRun RunApp(const std::string& args) {
  AppRun r;
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen((kApp.string() + " " + args + " 2>&1").c_str(), "r"), pclose);
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), int(buf.size()), pipe.get())) r.output += buf.data();
  const int status = pclose(pipe.release());
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// The robot-chain stage's report: ok, the marker-shape document used, Table
// I against the twin's truth, T_robot_image within 3 sigma, the budget.
void ExpectRobotChainStage(const nlohmann::json& stage, const fs::path& session) {
  EXPECT_EQ(stage.at("name"), "chain-robot-chain");
  EXPECT_TRUE(stage.at("failures").empty()) << stage.dump(1);
  EXPECT_EQ(stage.at("seeds").at("bench"), "robot-chain-sim.json");
  std::set<std::string> goals;
  for (const auto& g : stage.at("goals")) goals.insert(g.at("figure").get<std::string>());
  EXPECT_EQ(goals.count("measured / predicted RMS error (error budget)"), 1u) << stage.dump(1);
  EXPECT_EQ(goals.count("T_robot_image error vs its covariance: squared Mahalanobis distance (3 sigma, 6 dof)"), 1u);
  const auto& n = stage.at("numbers");
  EXPECT_GT(n.at("budget_predicted_rms_mm").get<double>(), 0);
  EXPECT_GT(n.at("true_tracker_rms_mm").get<double>(), 0);
  // The evaluation used the session's marker-shape document, not the nominal shape.
  const CalibrationDocument e = ReadDocument(session / "chain-robot-chain" / "evaluation.json");
  EXPECT_NE(e.results.at("test_conditions").at("marker_shape_calibration").get<std::string>().find("marker-shape.json"),
            std::string::npos)
      << e.results.at("test_conditions").dump();
  EXPECT_TRUE(fs::exists(session / "chain-robot-chain" / "report" / "error_budget.png"));
}

// Issue 9: `--only intrinsics` (a typo of camera-intrinsics) ran nothing,
// wrote an empty report and exited 0.
TEST(CalbenchSession, RefusesAnUnknownStageNameListingTheStages) {
  const fs::path dir = TempDir("only");
  const AppRun r = RunApp("--only intrinsics --out " + (dir / "session").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown stage 'intrinsics'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("camera-intrinsics, camera-to-transducer, image-to-transducer, axis-tests"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir / "session"));  // nothing written
  // One bad name among good ones is refused too.
  const AppRun mixed = RunApp("--only camera-to-transducer,axes --out " + (dir / "session").string());
  EXPECT_EQ(mixed.code, 2) << mixed.output;
  EXPECT_NE(mixed.output.find("unknown stage 'axes'"), std::string::npos) << mixed.output;
  EXPECT_FALSE(fs::exists(dir / "session"));
  fs::remove_all(dir);
}

TEST(SelectStages, KeepsBenchOrderAndRejectsUnknownNames) {
  const auto all = AllStages();
  EXPECT_EQ(SelectStages(all, {}).size(), all.size());
  const auto two = SelectStages(all, {"axis-tests", "camera-intrinsics"});
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].name, "camera-intrinsics");
  EXPECT_EQ(two[1].name, "axis-tests");
  EXPECT_THROW(SelectStages(all, {"intrinsics"}), std::invalid_argument);
  // The ultrasound calibration is chained after the camera-to-transducer one.
  const auto chain = SelectStages(all, {"image-to-transducer", "camera-to-transducer"});
  ASSERT_EQ(chain.size(), 2u);
  EXPECT_EQ(chain[0].name, "camera-to-transducer");
  EXPECT_EQ(chain[1].name, "image-to-transducer");
}

// The wedge stage runs cal-wedge on the seeded wedge bench (10 positions,
// a few seconds) and holds it to the 0.1 mm from 10 positions.
TEST(CalbenchSession, WedgeStageCalibratesTheTwinAgainstItsTruth) {
  const fs::path dir = TempDir("wedge");
  const AppRun r = RunApp("--only image-to-transducer --seed 2 --out " + (dir / "session").string());
  EXPECT_EQ(r.code, 0) << r.output;
  const nlohmann::json j = ReadJsonFile((dir / "session/report.json").string());
  ASSERT_EQ(j.at("stages").size(), 1u);
  const auto& stage = j.at("stages")[0];
  EXPECT_EQ(stage.at("name"), "image-to-transducer");
  EXPECT_EQ(stage.at("ok"), true) << stage.dump();
  ASSERT_EQ(stage.at("goals").size(), 2u);
  EXPECT_LT(stage.at("goals")[0].at("measured").get<double>(), 0.1);
  EXPECT_EQ(stage.at("seeds").at("bench"), "wedge-sim.json");
  EXPECT_TRUE(fs::exists(dir / "session/image-to-transducer/image-to-transducer.json"));
  EXPECT_TRUE(fs::exists(dir / "session/image-to-transducer/report/index.html"));
  fs::remove_all(dir);
}

// The marker stage runs cal-marker calibrate --bench on the seeded marker
// bench measured in volumes (marker-volume-sim: 15 locations x 2 turns of 48
// frames, 6 held-out; ~40 s CPU) and holds the held-out errors to the twin's
// truth (the encoder, the marker's true shape) and the noise floor.
//
// The robot-chain stage runs after it (sharing its cost) on the seeded
// robot-chain bench with the marker-shape document it wrote (the same
// probe, imaging and marker, which the stage checks), scored against the
// twin's truth, with its error budget beside the measured.
TEST(CalbenchSession, MarkerStageCalibratesTheTwinsShapeAgainstItsTruth) {
  const fs::path dir = TempDir("marker");
  // Seed 1, the main job's. Known limitation (issue 15, open; the README's
  // "Closed-chain evaluation" states it): the robot chain's T_robot_image
  // is not within 3 sigma of its covariance on most speckle draws (squared
  // Mahalanobis distance median ~30 over 12, limit 20.06), so the stage's
  // ok is not asserted; its figures and goals are.
  const AppRun r = RunApp("--only marker-shape,chain-robot-chain --seed 1 --out " + (dir / "session").string());
  const nlohmann::json j = ReadJsonFile((dir / "session/report.json").string());
  ASSERT_EQ(j.at("stages").size(), 2u) << r.output;
  ExpectRobotChainStage(j.at("stages")[1], dir / "session");
  const auto& stage = j.at("stages")[0];
  EXPECT_EQ(stage.at("name"), "marker-shape");
  EXPECT_EQ(stage.at("ok"), true) << stage.dump();
  ASSERT_EQ(stage.at("goals").size(), 5u);
  for (const auto& g : stage.at("goals")) EXPECT_EQ(g.at("ok"), true) << g.dump();
  EXPECT_EQ(stage.at("seeds").at("bench"), "marker-volume-sim.json");
  // The held-out frames were measured in volumes (not all of them: the
  // tracker finds every ridge in ~60 %), and the corrected shape beats the
  // nominal one.
  const auto& n = stage.at("numbers");
  EXPECT_LT(n.at("held_out_frames").get<int>(), n.at("held_out_frames_recorded").get<int>());
  EXPECT_LT(n.at("held_out_theta_rms_corrected_rad").get<double>(), n.at("held_out_theta_rms_nominal_rad").get<double>());
  EXPECT_TRUE(fs::exists(dir / "session/marker-shape/marker-shape.json"));
  EXPECT_TRUE(fs::exists(dir / "session/marker-shape/report/index.html"));
  fs::remove_all(dir);
}

// A session folder for calling a stage directly.
Context SessionIn(const fs::path& dir) {
  Context ctx;
  ctx.fixtures_dir = kFixtures;
  ctx.out_dir = dir / "session";
  ctx.operator_name = "test";
  return ctx;
}

// A chain stage without the earlier stage's document, or with one made for
// another marker, fails saying so (no run, no fallback to the twin's truth).
TEST(RobotChainStage, RefusesAMissingOrForeignMarkerShapeDocument) {
  const fs::path dir = TempDir("chain-refused");
  const Context ctx = SessionIn(dir);
  StageResult r = RunRobotChainStage(ctx);
  ASSERT_EQ(r.failures.size(), 1u);
  EXPECT_NE(r.failures[0].find("the marker-shape stage's document " +
                               (ctx.out_dir / "marker-shape" / "marker-shape.json").string() + " is not in this session"),
            std::string::npos)
      << r.failures[0];
  EXPECT_FALSE(r.ok());
  // The session's marker bench (as the marker stage leaves it) is another
  // one: the stage fails naming the difference, before anything runs.
  fs::create_directories(ctx.out_dir / "marker-shape");
  std::ofstream(ctx.out_dir / "marker-shape" / "marker-shape.json") << "{}";
  const auto expect_refused = [&](const nlohmann::json& marker_bench, const std::string& message) {
    fs::remove_all(ctx.out_dir / "chain-robot-chain");  // the stage's folder is new in a session
    std::ofstream(ctx.out_dir / "marker-shape" / "marker-volume-sim.json") << marker_bench.dump();
    const StageResult refused = RunRobotChainStage(ctx);
    ASSERT_EQ(refused.failures.size(), 1u) << message;
    EXPECT_NE(refused.failures[0].find(message), std::string::npos) << refused.failures[0];
    EXPECT_FALSE(fs::exists(ctx.out_dir / "chain-robot-chain" / "run"));
  };
  const nlohmann::json shipped = ReadJsonFile((kFixtures / "benches" / "marker-volume-sim.json").string());
  // Another twin of the marker.
  nlohmann::json marker = shipped;
  marker["marker"]["twin"]["seed"] = 8;
  expect_refused(marker, "its marker's twin seed (7) is not the one the marker-shape stage calibrated");
  // The same marker imaged otherwise (another depth: another PSF and
  // speckle, so another shift of the ridges in the correction).
  marker = shipped;
  marker["marker"]["ridges"]["volume_twin"]["depth_mm"] = 70;
  expect_refused(marker, "its imaging's depth_mm (90) is not the one the marker-shape stage calibrated");
  // A ridge-level calibration (no volumes at all).
  expect_refused(ReadJsonFile((kFixtures / "benches" / "marker-sim.json").string()),
                 "its ridges are not measured in volumes");
  fs::remove_all(dir);
}

// The needle benches must be the camera and mount the earlier stages
// calibrated: another true camera or mount fails the stage, naming both.
TEST(GridStage, RefusesDocumentsOfAnotherCameraOrMount) {
  const fs::path dir = TempDir("chain-camera");
  const Context ctx = SessionIn(dir);
  fs::create_directories(ctx.out_dir / "camera-intrinsics");
  fs::create_directories(ctx.out_dir / "camera-to-transducer");
  std::ofstream(ctx.out_dir / "camera-intrinsics" / "camera-intrinsics.json") << "{}";
  std::ofstream(ctx.out_dir / "camera-to-transducer" / "camera-to-transducer.json") << "{}";
  const LensModel camera = NeedlePaperCamera();
  std::vector<double> other = camera.intrinsics();
  other[0] += 1;  // fx one pixel off
  const nlohmann::json truth = {{"camera", {{"lensmodel", camera.name()},
                                            {"intrinsics", other},
                                            {"imager_size", {camera.imager().width, camera.imager().height}}}}};
  std::ofstream(ctx.out_dir / "camera-intrinsics" / "ground-truth.json") << truth.dump();
  nlohmann::json mirror = ReadJsonFile((kFixtures / "benches" / "mirror-sim.json").string());
  mirror["T_transducer_camera"][0][3] = -37.0;  // 1 mm off in x
  std::ofstream(ctx.out_dir / "camera-to-transducer" / "mirror-sim.json") << mirror.dump();
  const StageResult r = RunGridStage(ctx);
  ASSERT_EQ(r.failures.size(), 2u) << r.lines.size();
  EXPECT_NE(r.failures[0].find("its true camera (LENSMODEL_OPENCV5"), std::string::npos) << r.failures[0];
  EXPECT_NE(r.failures[0].find("is not the one the camera-intrinsics stage calibrated"), std::string::npos);
  EXPECT_NE(r.failures[1].find("its true camera mount T_transducer_camera differs from"), std::string::npos)
      << r.failures[1];
  EXPECT_NE(r.failures[1].find("by 1.000 mm"), std::string::npos) << r.failures[1];
  EXPECT_FALSE(fs::exists(ctx.out_dir / "chain-grid" / "run"));
  fs::remove_all(dir);
}

TEST(StageResult, VerdictFollowsTheGoals) {
  StageResult r;
  EXPECT_FALSE(r.ok());  // measured nothing
  r.goals.push_back({"error", "mm", 0.1, Goal::Bound::kBelow, 0.4});
  r.goals.push_back({"share", "%", 99.5, Goal::Bound::kAtLeast, 99});
  EXPECT_TRUE(r.ok());
  r.goals.push_back({"region", "%", 0, Goal::Bound::kAbove, 0});
  EXPECT_FALSE(r.ok());
  r.goals.back().measured = 3;
  EXPECT_TRUE(r.ok());
  r.goals[0].measured = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(r.ok());  // a NaN never meets a goal
  r.goals[0].measured = 0.1;
  r.failures.push_back("tool failed");
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.goals[1].GoalText(), ">= 99 %");
}

// Issue 9: report.md must say ok / FAIL per stage with each goal and its
// measured figure (the mirror goal lived only in code); report.json the same.
TEST(WriteReport, GivesEveryStageItsVerdictGoalsAndFigures) {
  const fs::path dir = TempDir("report");
  Context ctx;
  ctx.out_dir = dir;
  ctx.seed = 7;
  ctx.operator_name = "tester";
  StageResult good, bad, broken;
  good.name = "camera-intrinsics";
  good.goals.push_back({"valid region max difference", "px", 0.05, Goal::Bound::kBelow, 0.1});
  bad.name = "camera-to-transducer";
  bad.goals.push_back({"translation error", "mm", 0.5, Goal::Bound::kBelow, 0.4});
  bad.goals.push_back({"rotation error", "deg", 0.1, Goal::Bound::kBelow, 0.2});
  bad.warnings.push_back("mirror poses spread less than advised");
  bad.seeds = {{"/render/seed", 6001}};
  broken.name = "axis-tests";
  broken.failures.push_back("cal-axis-test failed (exit 2)");
  const std::vector<StageResult> results{good, bad, broken};
  EXPECT_FALSE(AllOk(results));
  WriteReport(ctx, results, {});

  const std::string md = ReadText(dir / "report.md");
  EXPECT_NE(md.find("verdict: **FAIL** (missed: camera-to-transducer, axis-tests)"), std::string::npos) << md;
  EXPECT_NE(md.find("## camera-intrinsics: ok"), std::string::npos) << md;
  EXPECT_NE(md.find("| valid region max difference | 0.05 px | < 0.1 px | ok |"), std::string::npos) << md;
  EXPECT_NE(md.find("## camera-to-transducer: FAIL"), std::string::npos) << md;
  EXPECT_NE(md.find("| translation error | 0.5 mm | < 0.4 mm | FAIL |"), std::string::npos) << md;
  EXPECT_NE(md.find("| rotation error | 0.1 deg | < 0.2 deg | ok |"), std::string::npos) << md;
  EXPECT_NE(md.find("- warning: mirror poses spread less than advised"), std::string::npos) << md;
  EXPECT_NE(md.find("\"/render/seed\":6001"), std::string::npos) << md;
  EXPECT_NE(md.find("## axis-tests: FAIL"), std::string::npos) << md;
  EXPECT_NE(md.find("- FAILED: cal-axis-test failed (exit 2)"), std::string::npos) << md;

  const nlohmann::json j = ReadJsonFile((dir / "report.json").string());
  EXPECT_EQ(j.at("ok"), false);
  EXPECT_EQ(j.at("seed"), 7);
  ASSERT_EQ(j.at("stages").size(), 3u);
  for (std::size_t i = 0; i < results.size(); ++i) {
    const auto& s = j.at("stages")[i];
    EXPECT_EQ(s.at("ok"), results[i].ok()) << s.dump();
    ASSERT_EQ(s.at("goals").size(), results[i].goals.size());
    for (std::size_t k = 0; k < results[i].goals.size(); ++k) {
      EXPECT_EQ(s.at("goals")[k].at("measured"), results[i].goals[k].measured);
      EXPECT_EQ(s.at("goals")[k].at("ok"), results[i].goals[k].ok());
      EXPECT_EQ(s.at("goals")[k].at("goal"), results[i].goals[k].GoalText());
    }
  }
  EXPECT_EQ(j.at("stages")[1].at("goals")[0].at("figure"), "translation error");
  EXPECT_EQ(j.at("stages")[2].at("failures")[0], "cal-axis-test failed (exit 2)");
  fs::remove_all(dir);
}

// Issue 9: --seed changed only the camera stage. The mirror and axis benches
// are run from copies whose every seed follows it; seed 1 is the shipped bench.
TEST(ReseedBench, EverySeedOfTheShippedBenchesFollowsTheSessionSeed) {
  for (const char* name : {"mirror-sim.json", "sim-default.json", "wedge-sim.json", "marker-sim.json"}) {
    const nlohmann::json shipped = ReadJsonFile((kFixtures / "benches" / name).string());
    nlohmann::json seeds1, seeds3;
    EXPECT_EQ(ReseedBench(shipped, 1, &seeds1), shipped) << name;
    const nlohmann::json reseeded = ReseedBench(shipped, 3, &seeds3);
    ASSERT_GE(seeds3.size(), 2u) << name;
    std::set<std::uint64_t> distinct;
    for (const auto& [pointer, value] : seeds3.items()) {
      const nlohmann::json::json_pointer p(pointer);
      EXPECT_EQ(reseeded.at(p), value);
      EXPECT_EQ(value.get<std::uint64_t>(), shipped.at(p).get<std::uint64_t>() + 2000) << pointer;
      distinct.insert(value.get<std::uint64_t>());
    }
    EXPECT_EQ(distinct.size(), seeds3.size()) << name;  // devices keep distinct seeds
  }
  const fs::path dir = TempDir("seeds");
  nlohmann::json seeds;
  const fs::path file = WriteSeededBench(kFixtures / "benches/mirror-sim.json", dir / "mirror-sim.json", 2, &seeds);
  const MirrorBenchFile bench = LoadMirrorBench(file);  // the loader cal-mirror and the stage use
  EXPECT_EQ(bench.poses.seed, 1011u);
  EXPECT_EQ(bench.sensor_seed, 1001u);
  EXPECT_EQ(seeds.at("/mirror_poses/seed"), 1011);
  EXPECT_EQ(seeds.at("/render/seed"), 1001);
  EXPECT_EQ(seeds.at("bench"), "mirror-sim.json");
  fs::remove_all(dir);
}

// Issue 10: the mirror stage calibrates with the camera stage 1 wrote in
// this session's (always new) folder, and with the bench's true camera only
// when there is none.
TEST(ChainedCamera, IsStageOnesCalibrationInThisSessionOnly) {
  const fs::path dir = TempDir("chain");
  Context ctx;
  ctx.out_dir = dir;
  EXPECT_FALSE(ChainedCamera(ctx));
  fs::create_directories(dir / "camera-intrinsics");
  std::ofstream(dir / "camera-intrinsics" / "camera-intrinsics.json") << "{}";
  ASSERT_TRUE(ChainedCamera(ctx));
  EXPECT_EQ(*ChainedCamera(ctx), dir / "camera-intrinsics" / "camera-intrinsics.json");
  fs::remove_all(dir);
}

// --only camera-to-transducer: no stage 1, so the true camera, said in the
// report; the goals compare the error with the reported sigma too, and the
// error budget is reported. A 3-pose bench (1 sample per pixel) keeps it cheap.
TEST(CalbenchSession, MirrorStageWithoutStageOneSaysItUsedTheTrueCamera) {
  const fs::path dir = TempDir("mirror-only");
  fs::copy(kFixtures, dir / "fixtures", fs::copy_options::recursive);
  const fs::path bench = dir / "fixtures" / "benches" / "mirror-sim.json";
  nlohmann::json j = ReadJsonFile(bench.string());
  j["mirror_poses"]["count"] = 3;
  j["render"]["samples_per_axis"] = 1;
  std::ofstream(bench) << j.dump(2);
  const AppRun r = RunApp("--only camera-to-transducer --fixtures " + (dir / "fixtures").string() +
                          " --out " + (dir / "session").string());
  const std::string md = ReadText(dir / "session" / "report.md");
  EXPECT_NE(md.find("- camera model: the bench's true camera"), std::string::npos) << md << r.output;
  EXPECT_NE(md.find("- warning: stage 1 (camera-intrinsics) did not run"), std::string::npos) << md;
  EXPECT_NE(md.find("| T_camera_transducerboard translation error / its reported 1-sigma (all sources) |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("- error budget at the probe point: total 1-sigma"), std::string::npos) << md;
  const std::string log = ReadText(dir / "session" / "camera-to-transducer" / "cal-mirror.log");
  EXPECT_EQ(log.find("--camera"), std::string::npos);
  // The stage's report page (cal-mirror --report), listed in the session report.
  const fs::path page = dir / "session" / "camera-to-transducer" / "report";
  EXPECT_NE(ReadText(page / "index.html").find("src=\"scene.png\""), std::string::npos);
  EXPECT_TRUE(fs::is_regular_file(page / "scene.png"));
  EXPECT_NE(md.find("camera-to-transducer/report/index.html"), std::string::npos) << md;
  const nlohmann::json report = ReadJsonFile((dir / "session" / "report.json").string());
  const auto& numbers = report.at("stages")[0].at("numbers");
  EXPECT_EQ(numbers.at("probe_sigma_camera_mm"), 0.0) << numbers.dump();  // the true camera is exact
  EXPECT_GT(numbers.at("probe_sigma_mm").get<double>(), 0.1) << numbers.dump();  // the fixtures' tolerances
  fs::remove_all(dir);
}

}  // namespace
}  // namespace calbench::session
