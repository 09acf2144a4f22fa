// cal-axis-test end to end: dry run, absent hardware, and kill -9 of the
// real process at arbitrary times followed by --resume.
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <set>
#include <thread>

#include "rigs/protocol/run_log.h"
#include "rigs/protocol/runner.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {
namespace {

using ::testing::HasSubstr;

// Starts the app with stdout+stderr to `out`; returns its pid.
pid_t Spawn(const std::vector<std::string>& args, const std::filesystem::path& out) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    std::vector<char*> argv = {const_cast<char*>(CALBENCH_AXIS_TEST_APP)};
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

int Wait(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

std::string Read(const std::filesystem::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), {}};
}

const std::string kBench = std::string(CALBENCH_FIXTURES_DIR) + "/benches/sim-default.json";

TEST(CalAxisTestApp, DryRunListsChecksAndTimesWithoutMoving) {
  TempDir dir;
  EXPECT_EQ(Wait(Spawn({"--bench", kBench, "--axis", "phantom_stage", "--targets", "6", "--dry-run"},
                       dir / "out.txt")),
            0);
  const std::string out = Read(dir / "out.txt");
  // home + 5 cycles x (2 reversals x (move, checkpoint) + 12 stops x (move,
  // settle, acquire)) + final checkpoint = 1 + 5 x 40 + 1.
  EXPECT_THAT(out, HasSubstr("protocol iso230-2 (202 steps)"));
  EXPECT_THAT(out, HasSubstr("estimated duration:"));
}

TEST(CalAxisTestApp, AbsentGpiochipFailsNamingItAndWritesNoRunLog) {
  if (std::filesystem::exists("/dev/gpiochip0")) GTEST_SKIP() << "gpiochip0 present";
  TempDir dir;
  const std::string bench = std::string(CALBENCH_FIXTURES_DIR) + "/benches/gpiod-stage.json";
  EXPECT_EQ(Wait(Spawn({"--bench", bench, "--axis", "phantom_stage", "--runlog",
                        (dir / "run.jsonl").string(), "-o", (dir / "r.json").string()},
                       dir / "out.txt")),
            1);
  EXPECT_THAT(Read(dir / "out.txt"), HasSubstr("gpiochip \"gpiochip0\" not available"));
  EXPECT_FALSE(std::filesystem::exists(dir / "run.jsonl"));
}

// Complete lines in file (0 if it does not exist yet).
int CountLines(const std::string& file) {
  std::ifstream in(file);
  int n = 0;
  for (std::string line; std::getline(in, line);) n += !in.eof();
  return n;
}

// SIGKILLs pid once its run log holds min_lines complete lines, or after
// 10 s whatever happened. A progress point rather than a delay: under load
// a fixed delay can land every kill before the log exists (or, on a fast
// machine, after the run).
void KillAtProgress(pid_t pid, const std::string& log, int min_lines) {
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (CountLines(log) < min_lines && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  ::kill(pid, SIGKILL);
}

TEST(CalAxisTestApp, KillNineAtArbitraryTimesThenResumeGivesSameReport) {
  TempDir dir;
  nlohmann::json j = DefaultBenchJson();
  j["devices"]["phantom_stage"]["sim"]["position_noise"] = 0;  // see iso230_run_test
  const std::string bench = WriteJson(dir / "bench.json", j).string();
  const auto run = [&](const std::string& log, const std::string& report, bool resume) {
    std::vector<std::string> a = {"--bench", bench, "--targets", "5", "-o", report};
    if (resume) {
      a.insert(a.end(), {"--resume", log});
    } else {
      a.insert(a.end(), {"--axis", "phantom_stage", "--runlog", log});
    }
    return a;
  };
  const std::string ref = (dir / "ref.jsonl").string();
  ASSERT_EQ(Wait(Spawn(run(ref, (dir / "ref.json").string(), false), dir / "o.txt")), 0);
  const auto ref_report = nlohmann::json::parse(Read(dir / "ref.json"));

  int resumed = 0;
  const int total_lines = CountLines(ref);
  ASSERT_GT(total_lines, 10);
  for (int lines : {2, total_lines / 3, 2 * total_lines / 3}) {
    const std::string log = (dir / ("run" + std::to_string(lines) + ".jsonl")).string();
    const std::string report = (dir / "r.json").string();
    const pid_t pid = Spawn(run(log, report, false), dir / "o.txt");
    KillAtProgress(pid, log, lines);
    const int first = Wait(pid);
    if (first == 0) continue;  // finished before the kill: nothing to resume
    ASSERT_EQ(first, -SIGKILL);
    if (!std::filesystem::exists(log)) continue;  // killed before the log existed
    ASSERT_EQ(Wait(Spawn(run(log, report, true), dir / "o.txt")), 0) << Read(dir / "o.txt");
    ++resumed;
    const auto samples = ReadSamples(log);
    std::set<size_t> steps;
    for (const auto& s : samples) EXPECT_TRUE(steps.insert(s["step"].get<size_t>()).second);
    EXPECT_EQ(samples.size(), 50u);
    EXPECT_EQ(nlohmann::json::parse(Read(report))["figures"], ref_report["figures"]) << lines;
  }
  EXPECT_GE(resumed, 2) << "kills did not land mid-run; the test proved little";
}

}  // namespace
}  // namespace calbench::rigs::testing
