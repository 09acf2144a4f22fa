// The ISO 230-2 protocol end to end on the simulated stage: backlash shows up
// as reversal B, compensation removes it, and a run killed at any step then
// resumed gives the same samples (each exactly once) and figures.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <functional>
#include <set>

#include "libcal/io/sha256.h"
#include "rigs/protocol/iso230_protocol.h"
#include "rigs/protocol/runner.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {
namespace {

Iso230Params Params(int targets, int cycles) {
  Iso230Params p;
  p.axis = "phantom_stage";
  p.reference = "phantom_interferometer";
  p.targets = targets;
  p.cycles = cycles;
  return p;
}

RunInfo InfoFor(const nlohmann::json& bench) {
  return {"test", "tester", "in-memory", Sha256Hex(bench.dump())};
}

// Loads a fresh bench (as a new process would) and runs or resumes.
RunResult RunIso(const nlohmann::json& bench, const Iso230Params& params,
              const std::filesystem::path& log, bool resume, RunControl& control) {
  Bench b = LoadBenchJson(bench, "test");
  const Protocol p = MakeIso230Protocol(params, b.devices.axis(params.axis));
  return resume ? ResumeRun(p, b.devices, InfoFor(bench), log, control)
                : StartRun(p, b.devices, InfoFor(bench), log, control);
}

accuracy::AxisFigures Figures(const std::filesystem::path& log, const Iso230Params& p) {
  return EvaluateIso230Samples(ReadSamples(log), p);
}

TEST(Iso230Run, UncompensatedBacklashOf20umShowsAsReversal) {
  TempDir dir;
  const nlohmann::json bench = DefaultBenchJson();  // 20 um backlash, no compensation
  RunControl control;
  ASSERT_EQ(RunIso(bench, Params(11, 5), dir / "run.jsonl", false, control).status,
            RunStatus::completed);
  const accuracy::AxisFigures f = Figures(dir / "run.jsonl", Params(11, 5));
  EXPECT_NEAR(f.reversal * 1000, 20, 2);
  EXPECT_NEAR(f.mean_reversal * 1000, -20, 2);  // x̄↑ - x̄↓: the carriage lags the motor
  // Noise is 0.5 um (interferometer) + 0.2 um (jitter): R is B plus a few um.
  EXPECT_GT(f.repeatability * 1000, 20);
  EXPECT_LT(f.repeatability * 1000, 26);
  EXPECT_LT(f.repeatability_up * 1000, 4);
}

TEST(Iso230Run, BacklashCompensationRemovesReversal) {
  TempDir dir;
  nlohmann::json bench = DefaultBenchJson();
  bench["devices"]["phantom_stage"]["backlash_compensation"]["enabled"] = true;
  RunControl control;
  ASSERT_EQ(RunIso(bench, Params(11, 5), dir / "run.jsonl", false, control).status,
            RunStatus::completed);
  const accuracy::AxisFigures f = Figures(dir / "run.jsonl", Params(11, 5));
  EXPECT_LT(f.reversal * 1000, 2);
  EXPECT_LT(f.repeatability * 1000, 5);
}

// Runs the protocol in a child process that SIGKILLs itself before step k.
void RunAndKillAt(const nlohmann::json& bench, const Iso230Params& params,
                  const std::filesystem::path& log, bool resume, size_t k) {
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    RunControl control;
    control.before_step = [k](size_t step) {
      if (step == k) ::kill(::getpid(), SIGKILL);
    };
    try {
      RunIso(bench, params, log, resume, control);
    } catch (...) {
      ::_exit(3);
    }
    ::_exit(0);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "child did not die at " << k;
}

class Iso230Resume : public ::testing::TestWithParam<std::vector<size_t>> {};

// With the shipped bench's noise on (0.2 um stage jitter, 0.5 um
// interferometer): every draw is keyed to its step, so the resumed samples
// and figures equal the uninterrupted ones exactly, not nearly.
TEST_P(Iso230Resume, KilledRunsResumeToIdenticalSamplesAndFigures) {
  TempDir dir;
  const nlohmann::json bench = DefaultBenchJson();
  ASSERT_GT(bench["devices"]["phantom_stage"]["sim"]["position_noise"].get<double>(), 0);
  ASSERT_GT(bench["devices"]["phantom_interferometer"]["noise"].get<double>(), 0);
  const Iso230Params params = Params(5, 5);
  RunControl control;
  ASSERT_EQ(RunIso(bench, params, dir / "ref.jsonl", false, control).status, RunStatus::completed);
  const auto reference = ReadSamples(dir / "ref.jsonl");
  ASSERT_EQ(reference.size(), 50u);

  const auto log = dir / "run.jsonl";
  const std::vector<size_t> kills = GetParam();
  for (size_t i = 0; i < kills.size(); ++i) {
    RunAndKillAt(bench, params, log, /*resume=*/i > 0, kills[i]);
    if (i == 1) std::ofstream(log, std::ios::app) << R"({"type":"sample","step":)";  // torn write
  }
  RunControl resume;
  ASSERT_EQ(RunIso(bench, params, log, true, resume).status, RunStatus::completed);

  const auto samples = ReadSamples(log);
  ASSERT_EQ(samples.size(), reference.size());
  std::set<size_t> steps;
  for (size_t s = 0; s < samples.size(); ++s) {
    EXPECT_TRUE(steps.insert(samples[s]["step"].get<size_t>()).second) << "duplicate sample";
    EXPECT_EQ(samples[s]["step"], reference[s]["step"]);
    EXPECT_EQ(samples[s]["tags"], reference[s]["tags"]);
    EXPECT_EQ(samples[s]["measured"].get<double>(), reference[s]["measured"].get<double>())
        << "step " << samples[s]["step"];
    EXPECT_EQ(samples[s]["commanded"], reference[s]["commanded"]);
  }
  const auto a = Figures(dir / "ref.jsonl", params), b = Figures(log, params);
  EXPECT_EQ(FiguresToJson(a, 1000), FiguresToJson(b, 1000));  // every figure, bit for bit
  EXPECT_NEAR(a.reversal * 1000, 20, 2);  // the figures are meaningful, not trivially equal
}

// Kill points: before homing, mid up-pass, at a reversal checkpoint, in the
// down pass, mid-cycle 3, just before the last step; some runs are killed
// twice (including while resuming) and one gets a torn last line.
INSTANTIATE_TEST_SUITE_P(KillPoints, Iso230Resume,
                         ::testing::Values(std::vector<size_t>{0}, std::vector<size_t>{5},
                                           std::vector<size_t>{17, 18},
                                           std::vector<size_t>{25, 60},
                                           std::vector<size_t>{90, 91, 140},
                                           std::vector<size_t>{161}));

TEST(Iso230Run, ResumeRefusesChangedBench) {
  TempDir dir;
  const nlohmann::json bench = DefaultBenchJson();
  RunAndKillAt(bench, Params(5, 2), dir / "run.jsonl", false, 10);
  nlohmann::json changed = bench;
  changed["devices"]["phantom_stage"]["max_speed"] = 30;
  RunControl c;
  EXPECT_THROW(RunIso(changed, Params(5, 2), dir / "run.jsonl", true, c), ProtocolError);
  EXPECT_EQ(RunIso(bench, Params(5, 2), dir / "run.jsonl", true, c).status, RunStatus::completed);
}

// A run killed after its stop record (before the report) must still give
// its report: resuming it succeeds without running or writing anything.
TEST(Iso230Run, ResumeOfCompletedRunReturnsCompletedAndLeavesLogAlone) {
  TempDir dir;
  const nlohmann::json bench = DefaultBenchJson();
  RunControl c;
  ASSERT_EQ(RunIso(bench, Params(5, 2), dir / "run.jsonl", false, c).status, RunStatus::completed);
  const auto size = std::filesystem::file_size(dir / "run.jsonl");
  Bench b = LoadBenchJson(bench, "test");
  const Protocol p = MakeIso230Protocol(Params(5, 2), b.devices.axis("phantom_stage"));
  const RunResult r = ResumeRun(p, b.devices, InfoFor(bench), dir / "run.jsonl", c);
  EXPECT_EQ(r.status, RunStatus::completed);
  EXPECT_EQ(r.next_step, p.steps.size());
  EXPECT_EQ(std::filesystem::file_size(dir / "run.jsonl"), size);
  EXPECT_EQ(b.devices.axis("phantom_stage").lifecycle(), Lifecycle::inactive);  // nothing moved
}

TEST(Iso230Run, OverrunLeavingNoTargetRangeIsRefusedWithTheAllowedRange) {
  Bench b = LoadBenchJson(DefaultBenchJson(), "test");
  Iso230Params p = Params(5, 2);
  p.overrun = 60;
  try {
    MakeIso230Protocol(p, b.devices.axis("phantom_stage"));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("overrun 60 mm is outside the allowed range (0, 49.5) mm "
                                               "for phantom_stage"));
  }
  p.overrun = 0;
  EXPECT_THROW(MakeIso230Protocol(p, b.devices.axis("phantom_stage")), std::invalid_argument);
  p.overrun = 49;
  EXPECT_NO_THROW(MakeIso230Protocol(p, b.devices.axis("phantom_stage")));
}

std::string EvaluationError(const std::filesystem::path& log) {
  try {
    EvaluateIso230RunLog(log, Iso230ParamsFromRunLog(log));
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

// Rewrites line `line` (from 1) of a run log.
void EditLine(const std::filesystem::path& log, size_t line,
              const std::function<void(nlohmann::json&)>& edit) {
  std::ifstream in(log);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  nlohmann::json j = nlohmann::json::parse(lines.at(line - 1));
  edit(j);
  lines.at(line - 1) = j.dump();
  std::ofstream out(log);
  for (const std::string& l : lines) out << l << "\n";
}

TEST(Iso230Run, BadSamplesAndParametersInTheLogAreNamedByFileAndLine) {
  TempDir dir;
  RunControl c;
  const auto log = dir / "run.jsonl";
  RunIso(DefaultBenchJson(), Params(5, 2), log, false, c);
  const auto copy = dir / "bad.jsonl";
  const auto fresh = [&] {
    std::filesystem::copy_file(log, copy, std::filesystem::copy_options::overwrite_existing);
  };
  // Line 1 is the start record, line 2 the first sample.
  fresh();
  EditLine(copy, 2, [](auto& j) { j["tags"].erase("cycle"); });
  EXPECT_THAT(EvaluationError(copy), ::testing::HasSubstr("run log " + copy.string() +
                                                          ": line 2: sample tags: \"cycle\" missing"));
  fresh();
  EditLine(copy, 3, [](auto& j) { j["tags"]["target"] = 9; });
  EXPECT_THAT(EvaluationError(copy),
              ::testing::HasSubstr("line 3: sample tags: \"target\" is integer 9 (expected an integer in [0, 4])"));
  fresh();
  EditLine(copy, 3, [&](auto& j) { j["tags"] = ReadRunLog(log).records[1]["tags"]; });
  EXPECT_THAT(EvaluationError(copy), ::testing::HasSubstr("line 3: ISO 230-2: target 0 up, cycle 0 "
                                                          "recorded twice (also run log " +
                                                          copy.string() + ": line 2)"));
  fresh();
  EditLine(copy, 1, [](auto& j) { j["protocol"]["parameters"]["cycles"] = "two"; });
  EXPECT_THAT(EvaluationError(copy), ::testing::HasSubstr("line 1: ISO 230-2 parameters: \"cycles\" is "
                                                          "string \"two\" (expected an integer >= 2)"));
  fresh();
  EXPECT_EQ(EvaluationError(copy), "(no error)");
}

TEST(Iso230Run, EvaluationRejectsMissingOrDuplicateSamples) {
  TempDir dir;
  RunControl c;
  RunIso(DefaultBenchJson(), Params(5, 2), dir / "run.jsonl", false, c);
  auto samples = ReadSamples(dir / "run.jsonl");
  auto dup = samples;
  dup.push_back(samples[3]);
  EXPECT_THROW(EvaluateIso230Samples(dup, Params(5, 2)), std::invalid_argument);
  samples.pop_back();
  EXPECT_THROW(EvaluateIso230Samples(samples, Params(5, 2)), std::invalid_argument);
}

}  // namespace
}  // namespace calbench::rigs::testing
