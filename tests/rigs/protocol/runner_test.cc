#include "rigs/protocol/runner.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "rigs/motion/trapezoid.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {
namespace {

using ::testing::HasSubstr;

RunInfo Info() { return {"test-1.0", "tester", "sim-default.json", "abc123"}; }

Step Home() { return {.kind = StepKind::home, .device = "phantom_stage"}; }
Step Move(double x) { return {.kind = StepKind::move, .device = "phantom_stage", .target = x}; }
Step Acquire() {
  return {.kind = StepKind::acquire, .device = "phantom_interferometer", .axis = "phantom_stage"};
}
Step Checkpoint() { return {.kind = StepKind::checkpoint}; }

std::vector<nlohmann::json> Records(const std::filesystem::path& p) { return ReadRunLog(p).records; }

TEST(Runner, SoftLimitViolationIsRefusedBeforeAnythingMoves) {
  TempDir dir;
  Bench b = LoadBenchJson(DefaultBenchJson(), "test");
  const Protocol p{"bad", {}, {Home(), Move(50), Move(250)}};
  RunControl control;
  try {
    StartRun(p, b.devices, Info(), dir / "run.jsonl", control);
    FAIL();
  } catch (const ProtocolError& e) {
    EXPECT_THAT(e.what(), HasSubstr("step 2 (move phantom_stage): target 250 outside soft limits [1, 199]"));
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "run.jsonl"));
  EXPECT_DOUBLE_EQ(b.carriages.at("phantom_stage")->position(), 87.3);  // never moved
  EXPECT_EQ(b.devices.axis("phantom_stage").lifecycle(), Lifecycle::inactive);
}

TEST(Runner, CheckNamesUnknownDevices) {
  Bench b = LoadBenchJson(DefaultBenchJson(), "test");
  Step s = Acquire();
  s.device = "laser";
  const auto problems = CheckProtocol({"p", {}, {Home(), s}}, b.devices);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_THAT(problems[0], HasSubstr("step 1 (acquire laser): no such reference measurement"));
}

TEST(Runner, EstimateMatchesSimulatedDuration) {
  TempDir dir;
  Bench b = LoadBenchJson(DefaultBenchJson(), "test");
  const std::vector<Step> body = {Move(10), Move(50), {.kind = StepKind::settle, .duration_s = 1}};
  Protocol p{"timed", {}, {Home(), Acquire()}};
  p.steps.insert(p.steps.end(), body.begin(), body.end());
  p.steps.push_back(Acquire());
  RunControl control;
  ASSERT_EQ(StartRun(p, b.devices, Info(), dir / "run.jsonl", control).status, RunStatus::completed);
  const auto samples = ReadSamples(dir / "run.jsonl");
  ASSERT_EQ(samples.size(), 2u);
  const double actual = samples[1]["t_s"].get<double>() - samples[0]["t_s"].get<double>();
  // By hand: 10 mm and 40 mm trapezoids at 40 mm/s, 400 mm/s^2, each + 0.1 s
  // settle, plus the 1 s dwell.
  const double by_hand = TrapezoidProfile(10, 40, 400).duration() +
                         TrapezoidProfile(40, 40, 400).duration() + 0.2 + 1;
  EXPECT_NEAR(EstimateDuration({"body", {}, body}, b.devices), by_hand, 1e-12);
  EXPECT_NEAR(actual, by_hand, 1e-3);
}

TEST(Runner, StartRecordHasProvenanceAndSamplesHaveValues) {
  TempDir dir;
  Bench b = LoadBenchJson(DefaultBenchJson(), "test");
  RunControl control;
  StartRun({"p", {{"k", 1}}, {Home(), Move(20), Acquire()}}, b.devices, Info(), dir / "run.jsonl",
           control);
  const auto r = Records(dir / "run.jsonl");
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r[0]["type"], "start");
  EXPECT_EQ(r[0]["bench_sha256"], "abc123");
  EXPECT_EQ(r[0]["tool_version"], "test-1.0");
  EXPECT_EQ(r[0]["operator"], "tester");
  EXPECT_EQ(r[0]["calibrations"]["phantom_stage"], "sim-phantom-stage-v1");
  EXPECT_EQ(r[0]["devices"], nlohmann::json({"phantom_interferometer", "phantom_stage"}));
  EXPECT_EQ(r[1]["type"], "sample");
  EXPECT_EQ(r[1]["step"], 2);
  EXPECT_DOUBLE_EQ(r[1]["commanded"].get<double>(), 20);
  EXPECT_NEAR(r[1]["measured"].get<double>(), 20, 0.03);  // backlash + noise
  EXPECT_EQ(r[2]["type"], "stop");
  EXPECT_EQ(r[2]["status"], "completed");
}

TEST(Runner, PauseTakesEffectAtNextCheckpointAndResumes) {
  TempDir dir;
  Bench b = LoadBenchJson(DefaultBenchJson(), "test");
  const Protocol p{"p", {}, {Home(), Move(20), Acquire(), Move(30), Checkpoint(), Move(40), Acquire()}};
  RunControl control;
  size_t current = 0, paused_at = 0;
  int pauses = 0;
  control.before_step = [&](size_t k) {
    current = k;
    if (k == 2) control.pause_requested = true;  // as the SIGINT handler does
  };
  control.on_pause = [&] {
    ++pauses;
    paused_at = current;
    return true;
  };
  EXPECT_EQ(StartRun(p, b.devices, Info(), dir / "run.jsonl", control).status, RunStatus::completed);
  EXPECT_EQ(pauses, 1);
  EXPECT_EQ(paused_at, 4u);  // the checkpoint, not step 2
  EXPECT_EQ(ReadSamples(dir / "run.jsonl").size(), 2u);
}

TEST(Runner, AbortStopsAndDisablesDevicesAndIsRecorded) {
  TempDir dir;
  Bench b = LoadBenchJson(DefaultBenchJson(), "test");
  const Protocol p{"p", {}, {Home(), Move(20), Checkpoint(), Move(40), Acquire()}};
  RunControl control;
  control.pause_requested = true;
  control.on_pause = [] { return false; };  // operator chooses abort
  const RunResult r = StartRun(p, b.devices, Info(), dir / "run.jsonl", control);
  EXPECT_EQ(r.status, RunStatus::aborted);
  EXPECT_EQ(r.next_step, 2u);
  EXPECT_EQ(b.devices.axis("phantom_stage").state(), AxisState::disabled);
  EXPECT_EQ(b.devices.axis("phantom_stage").lifecycle(), Lifecycle::inactive);
  // Never went to 40 (20 um backlash + jitter from 20).
  EXPECT_NEAR(b.carriages.at("phantom_stage")->position(), 20, 0.022);
  const auto rec = Records(dir / "run.jsonl");
  EXPECT_EQ(rec.back()["type"], "stop");
  EXPECT_EQ(rec.back()["status"], "aborted");
}

TEST(Runner, PromptNeedsOperatorConfirmation) {
  TempDir dir;
  Bench b = LoadBenchJson(DefaultBenchJson(), "test");
  const Protocol p{"p", {}, {{.kind = StepKind::prompt, .text = "mount the phantom"}, Home()}};
  RunControl declined;
  EXPECT_EQ(StartRun(p, b.devices, Info(), dir / "a.jsonl", declined).status, RunStatus::aborted);
  EXPECT_EQ(b.devices.axis("phantom_stage").state(), AxisState::disabled);  // never homed
  RunControl ok;
  std::string asked;
  ok.on_prompt = [&](const std::string& text) {
    asked = text;
    return true;
  };
  EXPECT_EQ(StartRun(p, b.devices, Info(), dir / "b.jsonl", ok).status, RunStatus::completed);
  EXPECT_EQ(asked, "mount the phantom");
  EXPECT_EQ(Records(dir / "b.jsonl")[1]["type"], "prompt");
}

TEST(Runner, DeviceFailureEndsRunAsFailedWithMessage) {
  TempDir dir;
  nlohmann::json j = DefaultBenchJson();
  j["devices"]["phantom_stage"]["sim"]["limit_max"] = 150;  // switch inside the soft range
  Bench b = LoadBenchJson(j, "test");
  const Protocol p{"p", {}, {Home(), Move(180), Acquire()}};
  RunControl control;
  const RunResult r = StartRun(p, b.devices, Info(), dir / "run.jsonl", control);
  EXPECT_EQ(r.status, RunStatus::failed);
  EXPECT_THAT(r.message, HasSubstr("phantom_stage: alarm: max limit switch hit"));
  EXPECT_EQ(r.next_step, 1u);
  const auto rec = Records(dir / "run.jsonl");
  EXPECT_EQ(rec.back()["status"], "failed");
  EXPECT_EQ(b.devices.axis("phantom_stage").lifecycle(), Lifecycle::inactive);
}

}  // namespace
}  // namespace calbench::rigs::testing
