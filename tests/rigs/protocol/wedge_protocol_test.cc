// The wedge acquisition end to end on the twins: the run folder's files and
// poses against the simulation's truth, resume after a kill giving the same
// files, and device failures that name the device and keep the frames.
#include "rigs/protocol/wedge_protocol.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <sstream>

#include "libcal/camera/opencv_api.h"
#include "libcal/io/document_error.h"
#include "libcal/io/sha256.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::AllOf;
using ::testing::HasSubstr;

const fs::path kFixtures = CALBENCH_FIXTURES_DIR;

// The shipped bench with a small image (fast to render) and the probe's
// design placement at 50 mm.
json SmallBench() {
  std::ifstream in(kFixtures / "benches/wedge-sim.json");
  json j = json::parse(in);
  j["wedge"]["scanner"]["width"] = 160;
  j["wedge"]["scanner"]["height"] = 120;
  j["wedge"]["probe"]["scan_lines"] = 64;
  return j;
}

WedgeParams ThreePositions() { return {.positions = 3, .step_mm = 2, .first = 48, .speed = 0, .dwell_s = 0.1}; }

RunInfo InfoFor(const json& bench) { return {"test", "tester", "in-memory", Sha256Hex(bench.dump())}; }

// A fresh rig (as a new process would load it), then start or resume.
RunResult RunWedge(const json& bench, const fs::path& run, bool resume, RunControl& control) {
  WedgeRig rig = LoadWedgeRigJson(bench, "test bench", kFixtures);
  return resume ? ResumeWedgeRun(rig, ThreePositions(), run, InfoFor(bench), control)
                : StartWedgeRun(rig, ThreePositions(), run, InfoFor(bench), control);
}

json Read(const fs::path& p) { return ReadJsonFile(p.string()); }

std::string Bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// truth/frame-NNN.json of a run folder.
json TruthOf(const fs::path& run, int index) {
  char stem[32];
  std::snprintf(stem, sizeof stem, "frame-%03d.json", index);
  return Read(run / "truth" / stem);
}

TransformError Error(const json& measured, const json& truth) {
  return CompareTransforms(TransformFromJson(measured), TransformFromJson(truth));
}

TEST(WedgeRun, ShortRunWritesManifestImagesRfAndPosesMatchingTruth) {
  TempDir dir;
  const json bench = SmallBench();
  RunControl control;
  const RunResult r = RunWedge(bench, dir / "run", false, control);
  ASSERT_EQ(r.status, RunStatus::completed) << r.message;

  const fs::path run = dir / "run";
  const json manifest = Read(run / "manifest.json");
  EXPECT_EQ(manifest.at("status"), "completed");
  ASSERT_EQ(manifest.at("frames").size(), 3u);
  const json imaging = Read(run / "truth/imaging.json");
  EXPECT_TRUE(imaging.contains("GROUND_TRUTH"));
  const double sigma_rad = 0.05 * std::numbers::pi / 180;
  double previous_true = 0;
  for (int i = 0; i < 3; ++i) {
    const json& f = manifest.at("frames").at(size_t(i));
    EXPECT_EQ(f.at("index"), i);
    const ImageU8 image = ReadImage((run / "frames" / f.at("image").get<std::string>()).string());
    EXPECT_EQ(image.width, 160);
    EXPECT_EQ(image.height, 120);
    // The RF file: its header, then lines x samples little-endian floats.
    const std::string rf = Bytes(run / "frames" / f.at("rf").get<std::string>());
    const size_t lines = f.at("rf_size").at("lines"), samples = f.at("rf_size").at("samples");
    EXPECT_EQ(lines, 64u);
    const std::string dims = "DimSize = " + std::to_string(samples) + " " + std::to_string(lines) + "\n";
    EXPECT_THAT(rf, HasSubstr(dims));
    const size_t header = rf.find("ElementDataFile = LOCAL\n") + std::string("ElementDataFile = LOCAL\n").size();
    EXPECT_EQ(rf.size() - header, lines * samples * sizeof(float));

    // Poses vs truth: each is truth with 0.1 mm / 0.05 deg noise per axis,
    // so the 3-axis error is below 5 sigma sqrt(3) (chance ~1e-5), and not
    // zero (the noise is on).
    const json truth = TruthOf(run, i);
    const json& tracker = f.at("tracker");
    for (const auto& [body, key] : {std::pair{"probe", "T_tracker_probe"},
                                    std::pair{"phantom_target", "T_tracker_phantom_target"}}) {
      const TransformError e = Error(tracker.at(body).at("T_tracker_body"), truth.at(key));
      EXPECT_LT(e.translation_mm, 5 * 0.1 * std::sqrt(3)) << body << " frame " << i;
      EXPECT_GT(e.translation_mm, 1e-4) << body << " frame " << i;
      EXPECT_LT(e.rotation_rad, 5 * sigma_rad * std::sqrt(3)) << body << " frame " << i;
    }
    // Every position is approached from below (backlash compensation), so
    // the carriage rests a constant lag (at most the 20 um backlash) behind
    // the commanded position, plus 0.5 um jitter; the tracker sees it within its noise: 0.1 mm per
    // pose plus 0.05 deg over the ~120 mm lever from the target to the
    // probe, ~0.2 mm 1 sigma: 1 mm is 5 sigma.
    const double nominal = 48 + 2 * i;
    EXPECT_NEAR(f.at("stage").at("commanded").get<double>(), nominal, 1e-9);
    const double true_position = truth.at("stage_true_position").get<double>();
    EXPECT_NEAR(true_position, nominal, 0.02 + 0.003);
    if (i > 0) {
      EXPECT_NEAR(true_position - previous_true, 2, 0.003) << "frame " << i;
    }
    previous_true = true_position;
    EXPECT_NEAR(f.at("stage").at("tracked").get<double>(), nominal, 1.0);
    // The probe is placed over the phantom as designed: all five faces imaged.
    int visible = 0;
    for (const json& face : truth.at("face_lines")) visible += face.at("visible").get<bool>();
    EXPECT_EQ(visible, 5) << "frame " << i;
  }
  // The stage moves the probe along the phantom's y axis: 2 mm between frames.
  const RigidTransform p0 = TransformFromJson(TruthOf(run, 0).at("T_phantom_transducer"));
  const RigidTransform p2 = TransformFromJson(TruthOf(run, 2).at("T_phantom_transducer"));
  EXPECT_NEAR((p2.translation() - p0.translation() - Eigen::Vector3d(0, 4, 0)).norm(), 0, 0.005);
  // The run log has one sample per frame, the tracked stage position as "measured".
  const auto samples = ReadSamples(WedgeRunLog(run));
  ASSERT_EQ(samples.size(), 3u);
  EXPECT_DOUBLE_EQ(samples[1].at("measured").get<double>(),
                   manifest.at("frames").at(1).at("stage").at("tracked").get<double>());
  EXPECT_EQ(WedgeParamsFromRun(run).positions, 3);
}

// A frame record without its clock times (a resumed process's clock
// restarts): everything else must be equal.
json WithoutTimes(json frame) {
  for (const char* body : {"probe", "phantom_target"}) frame["tracker"][body].erase("t_s");
  return frame;
}

TEST(WedgeRun, ResumeAfterKillsGivesTheFilesOfAnUninterruptedRun) {
  TempDir dir;
  const json bench = SmallBench();
  RunControl control;
  ASSERT_EQ(RunWedge(bench, dir / "a", false, control).status, RunStatus::completed);
  // Steps: 0 home, then per frame move, settle, acquire, checkpoint (1 + 4i).
  // Killed at frame 1's settle (after its move), then at frame 2's move.
  RunAndKillAt([&](RunControl& c) { RunWedge(bench, dir / "b", false, c); }, 6);
  RunAndKillAt([&](RunControl& c) { RunWedge(bench, dir / "b", true, c); }, 9);
  // A crash inside frame 2's acquisition: partial files that were never logged.
  std::ofstream(dir / "b" / "frames/frame-002.png") << "torn";
  std::ofstream(dir / "b" / "frames/frame-002.json") << "{";
  ASSERT_EQ(RunWedge(bench, dir / "b", true, control).status, RunStatus::completed);

  const json ma = Read(dir / "a" / "manifest.json"), mb = Read(dir / "b" / "manifest.json");
  ASSERT_EQ(mb.at("frames").size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(WithoutTimes(ma.at("frames")[i]), WithoutTimes(mb.at("frames")[i])) << "frame " << i;
    const std::string stem = "frame-00" + std::to_string(i);
    for (const std::string& f : {"frames/" + stem + ".png", "frames/" + stem + ".rf.mha", "truth/" + stem + ".json"})
      EXPECT_TRUE(Bytes(dir / "a" / f) == Bytes(dir / "b" / f)) << f << " differs";
  }
  EXPECT_EQ(Bytes(dir / "a" / "truth/imaging.json"), Bytes(dir / "b" / "truth/imaging.json"));
  EXPECT_EQ(ReadSamples(WedgeRunLog(dir / "b")).size(), 3u);  // each frame recorded once
  for (const fs::directory_entry& e : fs::directory_iterator(dir / "b" / "frames"))
    EXPECT_FALSE(e.path().filename().string().starts_with(".")) << "leftover " << e.path();
}

TEST(WedgeRun, StageThatStopsAnsweringIsNamedAndKeepsTheFrames) {
  TempDir dir;
  const json bench = SmallBench();
  WedgeRig rig = LoadWedgeRigJson(bench, "test bench", kFixtures);
  RunControl control;
  // The stage's E-stop trips 100 motor steps into the move to frame 2.
  const std::shared_ptr<SimCarriage> carriage = rig.bench.carriages.at("probe_stage");
  control.before_step = [carriage](size_t step) {
    if (step == 9) carriage->set_estop_after_steps(100);
  };
  const RunResult r = StartWedgeRun(rig, ThreePositions(), dir / "run", InfoFor(bench), control);
  EXPECT_EQ(r.status, RunStatus::failed);
  EXPECT_THAT(r.message, HasSubstr("probe_stage"));
  const json manifest = Read(dir / "run" / "manifest.json");
  EXPECT_EQ(manifest.at("status"), "failed");
  EXPECT_THAT(manifest.at("message").get<std::string>(), HasSubstr("probe_stage"));
  ASSERT_EQ(manifest.at("frames").size(), 2u);
  for (const json& f : manifest.at("frames")) {
    EXPECT_TRUE(fs::exists(dir / "run" / "frames" / f.at("image").get<std::string>()));
    EXPECT_TRUE(fs::exists(dir / "run" / "frames" / f.at("rf").get<std::string>()));
  }
  EXPECT_EQ(rig.tracker->lifecycle(), Lifecycle::inactive);  // shut down with the stage
}

TEST(WedgeRun, TrackerThatStopsAnsweringIsNamedAndKeepsTheFrames) {
  TempDir dir;
  json bench = SmallBench();
  bench["wedge"]["tracker"]["sim"]["stop_answering_after"] = 4;  // two poses per frame
  RunControl control;
  const RunResult r = RunWedge(bench, dir / "run", false, control);
  EXPECT_EQ(r.status, RunStatus::failed);
  EXPECT_THAT(r.message, AllOf(HasSubstr("optical_tracker"), HasSubstr("stopped answering")));
  EXPECT_EQ(Read(dir / "run" / "manifest.json").at("frames").size(), 2u);
}

TEST(WedgeRun, ProbeBodyNotVisibleIsNamed) {
  TempDir dir;
  json bench = SmallBench();
  bench["wedge"]["tracker"]["sim"]["hidden_bodies"] = {"probe"};
  RunControl control;
  const RunResult r = RunWedge(bench, dir / "run", false, control);
  EXPECT_EQ(r.status, RunStatus::failed);
  EXPECT_THAT(r.message, AllOf(HasSubstr("optical_tracker"), HasSubstr("\"probe\""), HasSubstr("not visible")));
  EXPECT_EQ(Read(dir / "run" / "manifest.json").at("frames").size(), 0u);
}

// The shipped bench as it is (640 x 480, 10 x 2 mm centred on the design
// placement): every position images all five faces, the positions are 2 mm
// apart in truth, and the tracker-measured stage positions follow them.
TEST(WedgeRun, ShippedBenchAcquiresTenFramesOfAllFiveFaces) {
  TempDir dir;
  WedgeRig rig = LoadWedgeRig(kFixtures / "benches/wedge-sim.json", kFixtures);
  EXPECT_EQ(rig.acquisition.positions, 10);
  EXPECT_DOUBLE_EQ(rig.acquisition.first, 41);  // 50 - 9 x 2 / 2
  RunControl control;
  const RunResult r = StartWedgeRun(rig, rig.acquisition, dir / "run", {}, control);
  ASSERT_EQ(r.status, RunStatus::completed) << r.message;
  const json manifest = Read(dir / "run" / "manifest.json");
  ASSERT_EQ(manifest.at("frames").size(), 10u);
  for (int i = 0; i < 10; ++i) {
    const json truth = TruthOf(dir / "run", i);
    int visible = 0;
    for (const json& face : truth.at("face_lines")) visible += face.at("visible").get<bool>();
    EXPECT_EQ(visible, 5) << "frame " << i;
    // Tracker noise (see above): 1 mm is 5 sigma.
    EXPECT_NEAR(manifest.at("frames")[size_t(i)].at("stage").at("tracked").get<double>(), 41 + 2 * i, 1.0);
  }
  const ImageU8 image = ReadImage((dir / "run" / "frames/frame-009.png").string());
  EXPECT_EQ(image.width, 640);
  EXPECT_EQ(image.height, 480);
}

// The stage carries the phantom: the probe stays put in the tracker frame,
// the phantom's target moves 2 mm per frame along the axis (the tracker
// sees the axis direction rotated by the phantom's orientation), and the
// probe moves -2 mm per frame relative to the phantom.
TEST(WedgeRun, StageCarryingThePhantomMovesThePhantomNotTheProbe) {
  TempDir dir;
  json bench = SmallBench();
  bench["wedge"]["carries"] = "phantom";
  RunControl control;
  ASSERT_EQ(RunWedge(bench, dir / "run", false, control).status, RunStatus::completed);
  const json t0 = TruthOf(dir / "run", 0), t2 = TruthOf(dir / "run", 2);
  const auto T = [](const json& t, const char* key) { return TransformFromJson(t.at(key)); };
  EXPECT_LT(CompareTransforms(T(t0, "T_tracker_probe"), T(t2, "T_tracker_probe")).translation_mm, 1e-9);
  const Eigen::Vector3d target_move =
      T(t2, "T_tracker_phantom_target").translation() - T(t0, "T_tracker_phantom_target").translation();
  const RigidTransform T_tracker_phantom = TransformFromJson(Read(dir / "run" / "truth/imaging.json").at("T_tracker_phantom_reference"));
  EXPECT_NEAR((target_move - T_tracker_phantom.rotation() * Eigen::Vector3d(0, 4, 0)).norm(), 0, 0.005);
  const Eigen::Vector3d probe_move =
      T(t2, "T_phantom_transducer").translation() - T(t0, "T_phantom_transducer").translation();
  EXPECT_NEAR((probe_move - Eigen::Vector3d(0, -4, 0)).norm(), 0, 0.005);
  // The tracker-measured stage position follows the phantom's stage too.
  const json manifest = Read(dir / "run" / "manifest.json");
  EXPECT_NEAR(manifest.at("frames")[2].at("stage").at("tracked").get<double>(), 52, 1.0);
}

TEST(WedgeRun, StartRefusesAFolderHoldingARun) {
  TempDir dir;
  const json bench = SmallBench();
  RunControl control;
  ASSERT_EQ(RunWedge(bench, dir / "run", false, control).status, RunStatus::completed);
  EXPECT_THAT([&] { RunWedge(bench, dir / "run", false, control); },
              ::testing::ThrowsMessage<ProtocolError>(HasSubstr("already holds a run")));
}

// A resume of a folder that holds no run (a mistyped --run-dir) is refused
// before anything is written: no frames/, truth/ or imaging truth there.
TEST(WedgeRun, ResumeRefusesAFolderWithoutARunWritingNothing) {
  TempDir dir;
  RunControl control;
  EXPECT_THAT([&] { RunWedge(SmallBench(), dir / "typo", true, control); },
              ::testing::ThrowsMessage<ProtocolError>(HasSubstr("holds no run to resume")));
  EXPECT_FALSE(fs::exists(dir / "typo"));
}

TEST(WedgeBench, ConfiguredButAbsentOrUnknownDevicesAreErrors) {
  const auto fails = [](json bench, const std::string& expected) {
    EXPECT_THAT([&] { LoadWedgeRigJson(bench, "test bench", kFixtures); },
                ::testing::ThrowsMessage<BenchError>(AllOf(HasSubstr("test bench"), HasSubstr(expected))))
        << expected;
  };
  json absent = SmallBench();
  absent["wedge"]["tracker"]["sim"]["absent"] = true;
  fails(absent, "/wedge/tracker");
  json no_stage = SmallBench();
  no_stage["wedge"]["stage"] = "needle_stage";
  fails(no_stage, "\"needle_stage\" is not a linear_axis");
  json real = SmallBench();
  real["wedge"]["tracker"]["backend"] = "ndi";
  fails(real, "backend \"ndi\" is not available for the tracker");
  json no_phantom = SmallBench();
  no_phantom["wedge"]["phantom"] = "no-such-phantom";
  fails(no_phantom, "no-such-phantom");
  json bad_acquisition = SmallBench();
  bad_acquisition["wedge"]["acquisition"] = {{"positons", 3}};
  fails(bad_acquisition, "/wedge/acquisition/positons");
  json no_section = SmallBench();
  no_section.erase("wedge");
  fails(no_section, "wedge");
  // A typo'd member is named, never a silent default.
  json typo = SmallBench();
  typo["wedge"]["refernce_position"] = 0;
  fails(typo, "/wedge/refernce_position");
  json tracker_typo = SmallBench();
  tracker_typo["wedge"]["tracker"]["noise"] = 0.1;
  fails(tracker_typo, "/wedge/tracker/noise");
  json medium_typo = SmallBench();
  medium_typo["wedge"]["medium"]["speed_of_sound_m_s"] = 1480;
  fails(medium_typo, "/wedge/medium/speed_of_sound_m_s");
  json probe_typo = SmallBench();
  probe_typo["wedge"]["probe"]["depth"] = 50;
  fails(probe_typo, "/wedge/probe/depth");
}

TEST(WedgeProtocol, PositionsOutsideTheSoftLimitsAreRefused) {
  WedgeRig rig = LoadWedgeRigJson(SmallBench(), "test bench", kFixtures);
  const WedgeParams p{.positions = 10, .step_mm = 2, .first = 85};
  EXPECT_THAT([&] { MakeWedgeProtocol(p, "probe_stage", rig.bench.devices.axis("probe_stage")); },
              ::testing::ThrowsMessage<std::invalid_argument>(AllOf(HasSubstr("position 8 at 101 mm"), HasSubstr("99"))));
  EXPECT_THROW(WedgeParamsFromJson({{"positions", 0}, {"step_mm", 2}, {"first", 0}, {"speed", 0}, {"dwell_s", 0}}),
               std::invalid_argument);
  EXPECT_EQ(WedgeParamsFromJson(ToJson(ThreePositions())).first, 48);
}

}  // namespace
}  // namespace calbench::rigs::testing
