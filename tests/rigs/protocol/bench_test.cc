#include "rigs/protocol/bench.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "libcal/io/sha256.h"
#include "rigs/gpiod/gpiod_stage.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

std::string LoadError(const nlohmann::json& j) {
  try {
    LoadBenchJson(j, "test.json");
  } catch (const BenchError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Bench, DefaultSimulatedBenchLoadsEveryDeviceWithoutHardware) {
  const Bench b = LoadBench(std::string(CALBENCH_FIXTURES_DIR) + "/benches/sim-default.json");
  EXPECT_EQ(b.name, "sim-default");
  EXPECT_EQ(b.sha256.size(), 64u);
  EXPECT_EQ(b.devices.axes.size(), 3u);  // phantom stage, needle stage, rotary
  EXPECT_TRUE(b.devices.robots.count("robot"));
  EXPECT_TRUE(b.devices.references.count("phantom_interferometer"));
  EXPECT_TRUE(dynamic_cast<RotaryAxis*>(b.devices.axes.at("marker_rotary").get()));
  EXPECT_TRUE(dynamic_cast<LinearAxis*>(b.devices.axes.at("needle_stage").get()));
  EXPECT_TRUE(dynamic_cast<SimClock*>(b.devices.clock.get()));
  for (const auto& [name, d] : b.devices.all()) EXPECT_EQ(d->lifecycle(), Lifecycle::inactive) << name;
  EXPECT_EQ(b.devices.calibration_ids.at("phantom_stage"), "sim-phantom-stage-v1");
  EXPECT_DOUBLE_EQ(b.devices.axes.at("phantom_stage")->limits().soft_max, 199);
  EXPECT_DOUBLE_EQ(b.carriages.at("phantom_stage")->config().backlash, 0.02);
}

TEST(Bench, AllDevicesOfDefaultBenchWork) {
  Bench b = LoadBench(std::string(CALBENCH_FIXTURES_DIR) + "/benches/sim-default.json");
  for (const auto& [name, d] : b.devices.all()) d->activate();
  Axis& rot = b.devices.axis("marker_rotary");
  rot.home();
  rot.move_absolute(3.14159);
  EXPECT_NEAR(b.carriages.at("marker_rotary")->position(), 3.14159, 2.0 / 5093);
  Robot& robot = *b.devices.robots.at("robot");
  Joints q = robot.joint_positions();
  q[0] += 0.2;
  robot.move_joints(q);
  EXPECT_NEAR(robot.joint_positions()[0], q[0], 1e-4);
}

TEST(Bench, ErrorsNameFileAndJsonPath) {
  nlohmann::json j = DefaultBenchJson();
  j["devices"]["phantom_stage"].erase("max_speed");
  EXPECT_THAT(LoadError(j), HasSubstr("test.json: /devices/phantom_stage: missing \"max_speed\""));
  j = DefaultBenchJson();
  j["devices"]["phantom_stage"]["soft_limits"][1] = "far";
  EXPECT_THAT(LoadError(j), HasSubstr("test.json: /devices/phantom_stage/soft_limits/1: expected a number"));
  j = DefaultBenchJson();
  j["clock"] = "steady";
  j["devices"]["robot"]["backend"] = "gpiod";
  EXPECT_THAT(LoadError(j), HasSubstr("/devices/robot/backend: backend \"gpiod\" is not available"));
  j = DefaultBenchJson();
  j["devices"]["phantom_interferometer"]["measures"] = "nothing";
  EXPECT_THAT(LoadError(j), HasSubstr("/devices/phantom_interferometer/measures:"));
  j = DefaultBenchJson();
  j["devices"]["phantom_stage"]["steps_per_unit"] = 0;
  EXPECT_THAT(LoadError(j), HasSubstr("phantom_stage: invalid configuration: steps per unit"));
}

TEST(Bench, NegativeTimesAndNoiseAreRefusedNamingFileAndJsonPath) {
  const auto with = [](const std::string& device, const std::string& pointer, double v) {
    nlohmann::json j = DefaultBenchJson();
    j["devices"][device][nlohmann::json::json_pointer(pointer)] = v;
    return LoadError(j);
  };
  EXPECT_THAT(with("phantom_stage", "/settle_time_s", -0.1),
              HasSubstr("test.json: /devices/phantom_stage/settle_time_s: expected a number >= 0, got -0.1"));
  EXPECT_THAT(with("phantom_stage", "/sim/position_noise", -0.0002),
              HasSubstr("test.json: /devices/phantom_stage/sim/position_noise: expected a number >= 0"));
  EXPECT_THAT(with("phantom_stage", "/sim/backlash", -0.02),
              HasSubstr("/devices/phantom_stage/sim/backlash: expected a number >= 0"));
  EXPECT_THAT(with("phantom_interferometer", "/noise", -0.0005),
              HasSubstr("test.json: /devices/phantom_interferometer/noise: expected a number >= 0"));
  EXPECT_THAT(with("robot", "/encoder_noise", -1e-5),
              HasSubstr("test.json: /devices/robot/encoder_noise: expected a number >= 0"));
  EXPECT_EQ(with("phantom_stage", "/settle_time_s", 0), "(no error)");
}

// Every member a device's loader does not read is refused by name, per
// device type and in each nested section: a typo ("steps_per_unti") must
// not fall back to a default silently.
TEST(Bench, ATypoInADeviceMemberIsNamedWithFileAndJsonPath) {
  const auto typo = [](const std::string& device, const std::string& pointer) {
    nlohmann::json j = DefaultBenchJson();
    j["devices"][device][nlohmann::json::json_pointer(pointer)] = 1;
    return LoadError(j);
  };
  EXPECT_THAT(typo("phantom_stage", "/steps_per_unti"),
              AllOf(HasSubstr("test.json: /devices/phantom_stage/steps_per_unti: unexpected member "
                              "\"steps_per_unti\" (a typo?); allowed: "),
                    HasSubstr("steps_per_unit")));
  EXPECT_THAT(typo("marker_rotary", "/sim/backlsh"),
              AllOf(HasSubstr("test.json: /devices/marker_rotary/sim/backlsh: unexpected member"), HasSubstr("backlash")));
  EXPECT_THAT(typo("needle_stage", "/homing/seek_sped"),
              AllOf(HasSubstr("/devices/needle_stage/homing/seek_sped: unexpected member"), HasSubstr("seek_speed")));
  EXPECT_THAT(typo("needle_stage", "/backlash_compensation/enable"),
              AllOf(HasSubstr("/devices/needle_stage/backlash_compensation/enable: unexpected member"),
                    HasSubstr("enabled")));
  EXPECT_THAT(typo("phantom_interferometer", "/nosie"),
              AllOf(HasSubstr("test.json: /devices/phantom_interferometer/nosie: unexpected member"), HasSubstr("noise")));
  EXPECT_THAT(typo("robot", "/repeatibility"),
              AllOf(HasSubstr("test.json: /devices/robot/repeatibility: unexpected member"), HasSubstr("repeatability")));
  EXPECT_THAT(typo("foot_switch", "/active_low"), HasSubstr("/devices/foot_switch/active_low: unexpected member"));
  // A camera reads no calibration_id: refused rather than ignored.
  const nlohmann::json camera = {
      {"bench", "t"}, {"devices", {{"cam", {{"type", "camera"}, {"backend", "sim"}, {"calibration_id", "c1"}}}}}};
  EXPECT_THAT(LoadError(camera), HasSubstr("test.json: /devices/cam/calibration_id: unexpected member"));
  // The gpiod section and its lines and pulse, parsed without the chip.
  const std::string gpiod = std::string(CALBENCH_FIXTURES_DIR) + "/benches/gpiod-stage.json";
  const auto gpiod_typo = [&](const std::string& pointer) {
    nlohmann::json j = ReadBenchFile(gpiod).json;
    j["devices"]["phantom_stage"][nlohmann::json::json_pointer(pointer)] = 1;
    try {
      LoadBenchJson(j, "hw.json", {.configure = false});
    } catch (const BenchError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_THAT(gpiod_typo("/gpiod/lines/stpe"), HasSubstr("hw.json: /devices/phantom_stage/gpiod/lines/stpe: unexpected"));
  EXPECT_THAT(gpiod_typo("/gpiod/pulse/step_hi_ns"), HasSubstr("/devices/phantom_stage/gpiod/pulse/step_hi_ns: unexpected"));
  EXPECT_THAT(gpiod_typo("/gpiod/chipp"), HasSubstr("/devices/phantom_stage/gpiod/chipp: unexpected"));
  // A member the loader reads but the file leaves out is still accepted.
  EXPECT_EQ(typo("phantom_stage", "/sim/lost_step_fraction"), "(no error)");
  EXPECT_EQ(typo("robot", "/max_joint_speed"), "(no error)");
}

// Every shipped bench with devices loads under the member check (the
// hardware ones without configuring: no gpiochip or camera here).
TEST(Bench, EveryShippedBenchLoads) {
  int benches = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(CALBENCH_FIXTURES_DIR) / "benches")) {
    const BenchFile f = ReadBenchFile(e.path());
    if (!f.json.contains("devices")) continue;  // mirror-sim: a scene, not a device bench
    EXPECT_NO_THROW(LoadBench(f, {.configure = false})) << e.path();
    ++benches;
  }
  EXPECT_GE(benches, 9);
}

// A device "type" of the wrong JSON type is named (it was nlohmann's
// type_error.302 with no file), and a hostile file nested 100,000 deep is
// refused by the bounded reader instead of crashing.
TEST(Bench, HostileBenchFilesAreNamedNotCrashes) {
  EXPECT_THAT(LoadError(nlohmann::json::parse(
                  R"({"bench": "t", "devices": {"x": {"type": 5, "backend": "sim"}}})")),
              HasSubstr("test.json: /devices/x/type"));
  EXPECT_THAT(LoadError(nlohmann::json::parse(
                  R"({"bench": "t", "devices": {"x": {"type": "linear_axis", "backend": 5}}})")),
              HasSubstr("test.json: /devices/x/backend"));
  TempDir dir;
  const auto path = dir / "deep.json";
  std::ofstream(path) << std::string(100000, '[') << std::string(100000, ']');
  try {
    LoadBench(path);
    ADD_FAILURE() << "deep bench file accepted";
  } catch (const BenchError& e) {
    EXPECT_THAT(e.what(), HasSubstr("deep.json"));
    EXPECT_THAT(e.what(), HasSubstr("nest"));
  }
}

TEST(Bench, DirectoryAsBenchFileIsNamedAsSuch) {
  TempDir dir;
  try {
    LoadBench(dir / "");
    FAIL();
  } catch (const BenchError& e) {
    EXPECT_THAT(e.what(), HasSubstr("is a directory, not a bench file"));
  }
  EXPECT_THROW(ResolveBenchFile((dir / "").string(), CALBENCH_FIXTURES_DIR), BenchError);
}

// --bench takes a fixture id like the other tools' fixture options, or a path.
TEST(Bench, BenchArgumentResolvesIdsAndPathsAndListsTheIdsThereAre) {
  const std::filesystem::path fixtures = CALBENCH_FIXTURES_DIR;
  EXPECT_EQ(ResolveBenchFile("sim-default", fixtures), fixtures / "benches" / "sim-default.json");
  TempDir dir;
  const auto own = WriteJson(dir / "mine.json", DefaultBenchJson());
  EXPECT_EQ(ResolveBenchFile(own.string(), fixtures), own);
  try {
    ResolveBenchFile("sim-defualt", fixtures);
    FAIL();
  } catch (const BenchError& e) {
    EXPECT_THAT(e.what(), HasSubstr("bench \"sim-defualt\": neither a bench file nor a bench id"));
    EXPECT_THAT(e.what(), HasSubstr("ids: " + calbench::rigs::testing::ShippedBenchIds() + ";"));
  }
  try {
    ResolveBenchFile((dir / "missing.json").string(), fixtures);
    FAIL();
  } catch (const BenchError& e) {
    EXPECT_THAT(e.what(), HasSubstr("missing.json: no such bench file"));
  }
}

TEST(Bench, UnknownAxisListsTheAxesThereAre) {
  const Bench b = LoadBenchJson(DefaultBenchJson(), "test.json", {.configure = false});
  try {
    b.devices.axis("nope");
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_THAT(e.what(), HasSubstr("nope: no such axis on this bench (there are: marker_rotary, "
                                    "needle_stage, phantom_stage)"));
  }
}

TEST(Bench, AbsentSimulatedDeviceFailsAtLoadNamingIt) {
  nlohmann::json j = DefaultBenchJson();
  j["devices"]["needle_stage"]["sim"]["absent"] = true;
  EXPECT_THAT(LoadError(j), HasSubstr("/devices/needle_stage: device not available: needle_stage:"));
}

// No LD_PRELOAD stand-in here: the real libgpiod looks for the chip and the
// container has none, so the load must fail, naming the device and chip.
TEST(Bench, AbsentGpiochipFailsBeforeAnythingMovesNamingTheChip) {
  nlohmann::json j = DefaultBenchJson();
  j["clock"] = "steady";
  j["devices"]["phantom_stage"]["backend"] = "gpiod";
  j["devices"]["phantom_stage"]["gpiod"] = {
      {"chip", "gpiochip-calbench-missing"},
      {"lines", {{"step", 17}, {"dir", 27}, {"enable", 22}, {"limit_min", 5},
                 {"limit_max", 6}, {"home", 13}, {"estop", 19}}}};
  j["devices"].erase("phantom_interferometer");  // observes only simulated stages
  for (auto& [name, d] : j["devices"].items())
    if (name != "phantom_stage") d["backend"] = "sim";
  const std::string e = LoadError(j);
  EXPECT_THAT(e, HasSubstr("/devices/phantom_stage: device not available: phantom_stage: "
                           "gpiochip \"gpiochip-calbench-missing\" not available"));
}

// The hardware bench fixture parses; configuring it needs its gpiochip.
TEST(Bench, HardwareBenchFixtureNamesItsChipWhenAbsent) {
  const std::string file = std::string(CALBENCH_FIXTURES_DIR) + "/benches/gpiod-stage.json";
  Bench b = LoadBench(file, {.configure = false});
  EXPECT_TRUE(dynamic_cast<SteadyClock*>(b.devices.clock.get()));
  EXPECT_DOUBLE_EQ(b.devices.axis("phantom_stage").limits().max_speed, 20);
  if (std::filesystem::exists("/dev/gpiochip0")) GTEST_SKIP() << "gpiochip0 present";
  try {
    LoadBench(file);
    FAIL();
  } catch (const BenchError& e) {
    EXPECT_THAT(e.what(), HasSubstr(file + ": /devices/phantom_stage: device not available: "
                                    "phantom_stage: gpiochip \"gpiochip0\" not available"));
  }
}

TEST(Bench, DefaultPulseTimingIsTwiceDrv8825Minimums) {
  std::ifstream in(std::string(CALBENCH_FIXTURES_DIR) + "/devices/drv8825.json");
  const auto min = nlohmann::json::parse(in)["timing_minimums_ns"];
  const PulseTiming t;
  EXPECT_EQ(t.step_high.count(), 2 * min["step_high"].get<int>());
  EXPECT_EQ(t.step_low.count(), 2 * min["step_low"].get<int>());
  EXPECT_EQ(t.dir_setup.count(), 2 * min["dir_setup"].get<int>());
}

TEST(Bench, SimulatedClockRefusedForHardware) {
  nlohmann::json j = DefaultBenchJson();
  j["devices"]["needle_stage"]["backend"] = "gpiod";
  EXPECT_THAT(LoadError(j), HasSubstr("/clock: a simulated clock cannot drive hardware devices"));
}

TEST(Bench, CameraBenchFixtureNamesItsCameraWithoutOpeningIt) {
  // /dev/video0 is absent here: the loader must not open it.
  const Bench b = LoadBench(std::string(CALBENCH_FIXTURES_DIR) + "/benches/camera-v4l2.json");
  ASSERT_EQ(b.cameras.size(), 1u);
  const BenchCamera& c = b.cameras.at("bench_camera");
  EXPECT_FALSE(c.simulated);
  EXPECT_EQ(c.capture.name, "bench_camera");
  EXPECT_EQ(c.capture.backend, "v4l2");
  EXPECT_EQ(c.capture.device, "/dev/video0");
  EXPECT_EQ(c.capture.width, 1280);
  EXPECT_EQ(c.capture.height, 960);
  EXPECT_DOUBLE_EQ(c.nominal_focal_px, 1000);
  EXPECT_TRUE(b.devices.all().empty());
}

TEST(Bench, CameraErrorsNameFileAndJsonPath) {
  const auto bench = [](nlohmann::json camera) {
    camera["type"] = "camera";
    return nlohmann::json{{"bench", "t"}, {"devices", {{"cam", camera}}}};
  };
  EXPECT_THAT(LoadError(bench({{"backend", "gige"}, {"device", "x"}, {"nominal_focal_px", 1}})),
              HasSubstr("test.json: /devices/cam/backend: backend \"gige\" is not available for a camera"));
  EXPECT_THAT(LoadError(bench({{"backend", "v4l2"}, {"nominal_focal_px", 900}})),
              HasSubstr("test.json: /devices/cam: missing \"device\""));
  EXPECT_THAT(LoadError(bench({{"backend", "v4l2"}, {"device", "/dev/video0"}, {"nominal_focal_px", 0}})),
              HasSubstr("/devices/cam/nominal_focal_px: expected a focal length > 0"));
  // A simulated camera needs neither.
  EXPECT_EQ(LoadError(bench({{"backend", "sim"}})), "(no error)");
}


// ---------------------------------------------------------------- the rigs' shared loader and run folder

// The file read once: its JSON, its name for messages and the SHA-256 of
// its bytes (the hash the resume check compares: a one-byte edit changes it).
TEST(BenchFile, ReadsTheJsonNameAndHashOfTheFile) {
  TempDir dir;
  const auto file = WriteJson(dir / "b.json", DefaultBenchJson());
  const BenchFile f = ReadBenchFile(file);
  EXPECT_EQ(f.json, DefaultBenchJson());
  EXPECT_EQ(f.source, file.string());
  EXPECT_EQ(f.sha256, Sha256File(file));
  EXPECT_EQ(LoadBench(f).sha256, f.sha256);
  std::ofstream(file, std::ios::app) << " ";
  EXPECT_NE(ReadBenchFile(file).sha256, f.sha256);
  std::ofstream(dir / "broken.json") << "{\"bench\": ";
  EXPECT_THAT([&] { ReadBenchFile(dir / "broken.json"); },
              ::testing::ThrowsMessage<BenchError>(HasSubstr("broken.json")));
  EXPECT_THAT([&] { ReadBenchFile(dir / ""); },
              ::testing::ThrowsMessage<BenchError>(HasSubstr("is a directory, not a bench file")));
}

// A rig's loader: the section's DocumentError becomes the BenchError naming
// the file and JSON path, and the rig carries the file's hash.
TEST(BenchFile, LoadBenchRigHashesTheFileAndNamesSectionErrors) {
  TempDir dir;
  nlohmann::json j = DefaultBenchJson();
  j["probe_section"] = {{"depth_mm", "deep"}};
  const auto file = WriteJson(dir / "rig.json", j);
  struct Rig {
    Bench bench;
    double depth_mm = 0;
  };
  const auto load = [&](const nlohmann::json& json, const std::string& source) {
    Rig rig{LoadBenchJson(json, source)};
    ReadBenchSection(json, source, "probe_section", [&](const JsonNode& s) { rig.depth_mm = s.At("depth_mm").Number(); });
    return rig;
  };
  EXPECT_THAT([&] { LoadBenchRig(file, load); },
              ::testing::ThrowsMessage<BenchError>(AllOf(HasSubstr("rig.json"), HasSubstr("/probe_section/depth_mm"))));
  j["probe_section"]["depth_mm"] = 40;
  WriteJson(file, j);
  const Rig rig = LoadBenchRig(file, load);
  EXPECT_EQ(rig.depth_mm, 40);
  EXPECT_EQ(rig.bench.sha256, Sha256File(file));
}

// A start never writes over a run; a resume needs one to continue. Both
// name the folder and say what to do.
TEST(RunFolder, AStartRefusesARunAndAResumeNeedsOne) {
  TempDir dir;
  const auto folder = dir / "run";
  EXPECT_NO_THROW(CheckRunFolder(folder, false));
  EXPECT_THAT([&] { CheckRunFolder(folder, true); },
              ::testing::ThrowsMessage<ProtocolError>(
                  AllOf(HasSubstr(folder.string()), HasSubstr("holds no run to resume"), HasSubstr("start a new run"))));
  std::filesystem::create_directories(folder);
  std::ofstream(RunLogIn(folder)) << "{}\n";
  EXPECT_EQ(RunLogIn(folder), folder / "run.jsonl");
  EXPECT_NO_THROW(CheckRunFolder(folder, true));
  EXPECT_THAT([&] { CheckRunFolder(folder, false); },
              ::testing::ThrowsMessage<ProtocolError>(
                  AllOf(HasSubstr(folder.string() + ": already holds a run (" + RunLogIn(folder).string() + ")"),
                        HasSubstr("continue it with --resume, or give a new folder"))));
  // A file where the folder should be: neither a start nor a resume.
  for (const bool resume : {false, true})
    EXPECT_THAT([&] { CheckRunFolder(RunLogIn(folder), resume); },
                ::testing::ThrowsMessage<ProtocolError>(
                    HasSubstr(RunLogIn(folder).string() + ": is a file, not a run folder; give a folder")));
}

// The protocol's own acquire device: there for the run (its samples are in
// the log), gone after it, also after a run that threw.
class CountingReference final : public PositionReference {
 public:
  CountingReference() : PositionReference("counter") {}
  double measure(uint64_t) override { return ++count; }
  int count = 0;
};

TEST(RunFolder, RunWithDeviceLendsTheDeviceForTheRunOnly) {
  TempDir dir;
  Bench b = LoadBenchJson(DefaultBenchJson(), "test");
  const Protocol p{"count", {},
                   {{.kind = StepKind::home, .device = "phantom_stage"},
                    {.kind = StepKind::acquire, .device = "counter", .axis = "phantom_stage"},
                    {.kind = StepKind::acquire, .device = "counter", .axis = "phantom_stage"}}};
  const RunInfo info{"test", "tester", "test", ""};
  RunControl control;
  auto counter = std::make_shared<CountingReference>();
  std::filesystem::create_directories(dir / "run");
  const RunResult r = RunWithDevice(false, p, b.devices, info, dir / "run", control, counter);
  EXPECT_EQ(r.status, RunStatus::completed) << r.message;
  EXPECT_EQ(counter->count, 2);
  EXPECT_EQ(ReadSamples(RunLogIn(dir / "run")).size(), 2u);
  EXPECT_FALSE(b.devices.references.count("counter"));
  // A second start into the same log throws (the runner refuses to create
  // it again): the device is still handed back.
  EXPECT_ANY_THROW(RunWithDevice(false, p, b.devices, info, dir / "run", control, counter));
  EXPECT_FALSE(b.devices.references.count("counter"));
  // A resume of the completed run changes nothing.
  EXPECT_EQ(RunWithDevice(true, p, b.devices, info, dir / "run", control, counter).status, RunStatus::completed);
  EXPECT_EQ(counter->count, 2);
}

}  // namespace
}  // namespace calbench::rigs::testing
