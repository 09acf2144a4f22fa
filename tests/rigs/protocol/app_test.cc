// cal-axis-test end to end: dry run, absent hardware, and kill -9 of the
// real process at arbitrary times followed by --resume.
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <sys/resource.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <set>
#include <thread>

#include "libcal/io/calibration_document.h"
#include "libcal/io/sha256.h"
#include "rigs/protocol/iso230_protocol.h"
#include "rigs/protocol/run_log.h"
#include "rigs/protocol/runner.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {
namespace {

using ::testing::HasSubstr;

// Starts the app with stdout+stderr to `out` (and stdin from `in`, if >= 0);
// `in_child` runs in the child just before exec. Returns its pid.
pid_t Spawn(const std::vector<std::string>& args, const std::filesystem::path& out, int in = -1,
            const std::function<void()>& in_child = nullptr,
            const std::vector<std::string>& wrapper = {}) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    if (in >= 0) ::dup2(in, 0);
    if (in_child) in_child();
    std::vector<char*> argv;
    for (const std::string& w : wrapper) argv.push_back(const_cast<char*>(w.c_str()));
    argv.push_back(const_cast<char*>(CALBENCH_AXIS_TEST_APP));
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

// Arguments of a short run (5 targets, default 5 cycles) on the shipped bench
// by id, noise on; or its --resume.
std::vector<std::string> RunArgs(const std::string& log, const std::string& report, bool resume,
                                 int cycles = 5) {
  std::vector<std::string> a = {"--bench", "sim-default", "-o", report};
  if (resume) {
    a.insert(a.end(), {"--resume", log});
  } else {
    a.insert(a.end(), {"--axis", "phantom_stage", "--targets", "5", "--cycles",
                       std::to_string(cycles), "--runlog", log});
  }
  return a;
}

nlohmann::json Figures(const std::filesystem::path& report) {
  return nlohmann::json::parse(Read(report)).at("results").at("figures");
}

void ExpectEachSampleOnce(const std::string& log, size_t n) {
  const auto samples = ReadSamples(log);
  std::set<size_t> steps;
  for (const auto& s : samples) EXPECT_TRUE(steps.insert(s["step"].get<size_t>()).second);
  EXPECT_EQ(samples.size(), n);
}

// kill -9 at progress points of the run log, then --resume: the report's
// figures are exactly the uninterrupted run's, with the shipped bench's
// noise on (0.2 um stage jitter, 0.5 um interferometer).
TEST(CalAxisTestApp, KillNineAtArbitraryTimesThenResumeGivesSameReport) {
  TempDir dir;
  const nlohmann::json shipped = DefaultBenchJson();
  ASSERT_GT(shipped["devices"]["phantom_stage"]["sim"]["position_noise"].get<double>(), 0);
  const std::string ref = (dir / "ref.jsonl").string();
  ASSERT_EQ(Wait(Spawn(RunArgs(ref, (dir / "ref.json").string(), false), dir / "o.txt")), 0)
      << Read(dir / "o.txt");
  const nlohmann::json ref_figures = Figures(dir / "ref.json");

  int resumed = 0;
  const int total_lines = CountLines(ref);
  ASSERT_GT(total_lines, 10);
  // The last point: every sample recorded, the stop record not yet.
  for (int lines : {2, total_lines / 3, 2 * total_lines / 3, total_lines - 1}) {
    const std::string log = (dir / ("run" + std::to_string(lines) + ".jsonl")).string();
    const std::string report = (dir / ("r" + std::to_string(lines) + ".json")).string();
    const pid_t pid = Spawn(RunArgs(log, report, false), dir / "o.txt");
    KillAtProgress(pid, log, lines);
    const int first = Wait(pid);
    if (first == 0) continue;  // finished before the kill: nothing to resume
    ASSERT_EQ(first, -SIGKILL);
    if (!std::filesystem::exists(log)) continue;  // killed before the log existed
    if (std::filesystem::exists(report)) continue;  // killed after the report: nothing lost
    ASSERT_EQ(Wait(Spawn(RunArgs(log, report, true), dir / "o.txt")), 0) << Read(dir / "o.txt");
    ++resumed;
    ExpectEachSampleOnce(log, 50);
    EXPECT_EQ(Figures(report), ref_figures) << "killed at line " << lines;
  }
  EXPECT_GE(resumed, 2) << "kills did not land mid-run; the test proved little";
}

// The kill between the last sample and the report leaves a completed run
// log and no report (the report is written atomically: a kill inside the
// write leaves none either). Reproduced as the state it leaves: a completed
// run whose report is gone. --resume and --report both write the report.
TEST(CalAxisTestApp, CompletedLogWithoutReportGetsItsReportFromResumeOrReport) {
  TempDir dir;
  const std::string log = (dir / "run.jsonl").string(), report = (dir / "r.json").string();
  ASSERT_EQ(Wait(Spawn(RunArgs(log, report, false, 2), dir / "o.txt")), 0) << Read(dir / "o.txt");
  const nlohmann::json figures = Figures(report);
  std::filesystem::remove(report);
  const auto log_size = std::filesystem::file_size(log);

  ASSERT_EQ(Wait(Spawn(RunArgs(log, report, true), dir / "o.txt")), 0) << Read(dir / "o.txt");
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("run already completed"));
  EXPECT_EQ(Figures(report), figures);
  EXPECT_EQ(std::filesystem::file_size(log), log_size);  // nothing appended, nothing re-run

  const std::string again = (dir / "again.json").string();
  ASSERT_EQ(Wait(Spawn({"--from-runlog", log, "-o", again}, dir / "o.txt")), 0) << Read(dir / "o.txt");
  EXPECT_EQ(Figures(again), figures);
  // The report is an axis-test calibration document naming the run log
  // (hashed), the bench and the devices' calibrations.
  const CalibrationDocument doc = ReadDocument(again);
  EXPECT_EQ(doc.kind, DocumentKind::kAxisTest);
  ASSERT_EQ(doc.provenance.inputs.size(), 1u);
  EXPECT_EQ(doc.provenance.inputs[0].path, log);
  EXPECT_EQ(doc.provenance.inputs[0].sha256, Sha256File(log));
  EXPECT_THAT(doc.provenance.fixture_ids, ::testing::Contains("sim-default"));
  // 2 cycles: the report says it is short of the standard's test.
  EXPECT_EQ(doc.results.at("measurement").at("meets_iso230_2_minimum"), false);
  EXPECT_THAT(doc.results.at("measurement").at("iso230_2_shortfall").get<std::string>(),
              HasSubstr("2 runs; ISO 230-2's test approaches each target 5 times"));
  EXPECT_EQ(doc.results.at("measurement").at("bench_sha256"),
            nlohmann::json::parse(Read(report)).at("results").at("measurement").at("bench_sha256"));
  // --report, the old spelling of --from-runlog, still works.
  const std::string old = (dir / "old.json").string();
  ASSERT_EQ(Wait(Spawn({"--report", log, "-o", old}, dir / "o.txt")), 0) << Read(dir / "o.txt");
  EXPECT_EQ(Figures(old), figures);
}

// The issue's reproduction: SIGKILL at the moment the report would appear
// (strace fault injection on the link() that publishes it), then --resume.
TEST(CalAxisTestApp, KillAtTheReportThenResumeWritesTheSameReport) {
  if (!std::filesystem::exists("/usr/bin/strace")) GTEST_SKIP() << "no strace";
  TempDir dir;
  const std::string log = (dir / "run.jsonl").string(), report = (dir / "r.json").string();
  const std::string ref_log = (dir / "ref.jsonl").string(), ref = (dir / "ref.json").string();
  ASSERT_EQ(Wait(Spawn(RunArgs(ref_log, ref, false, 2), dir / "o.txt")), 0);
  const int killed = Wait(Spawn(RunArgs(log, report, false, 2), dir / "o.txt", -1, nullptr,
                                {"/usr/bin/strace", "-f", "-o", "/dev/null", "-e",
                                 "inject=?link,?linkat:signal=SIGKILL"}));  // ?: either may not exist
  if (killed == 1 && Read(dir / "o.txt").find("ptrace") != std::string::npos)
    GTEST_SKIP() << "ptrace not permitted: " << Read(dir / "o.txt");
  ASSERT_EQ(killed, -SIGKILL) << Read(dir / "o.txt");  // strace dies of its tracee's signal
  ASSERT_FALSE(std::filesystem::exists(report));
  ASSERT_TRUE(RunCompleted(ReadRunLog(log)));
  ASSERT_EQ(Wait(Spawn(RunArgs(log, report, true), dir / "o.txt")), 0) << Read(dir / "o.txt");
  EXPECT_EQ(Figures(report), Figures(ref));
}

TEST(CalAxisTestApp, UnwritableReportPathIsRefusedBeforeTheRun) {
  TempDir dir;
  const std::string log = (dir / "run.jsonl").string();
  const auto refused = [&](const std::string& report, const std::string& message) {
    EXPECT_EQ(Wait(Spawn(RunArgs(log, report, false, 2), dir / "o.txt")), 2) << report;
    EXPECT_THAT(Read(dir / "o.txt"), HasSubstr(message)) << report;
    EXPECT_FALSE(std::filesystem::exists(log)) << "ran although the report could not be written";
  };
  refused((dir / "missing-dir" / "r.json").string(), "missing-dir does not exist");
  refused((dir / "").string(), "is a directory; give a file name");
  const auto existing = dir / "old.json";
  std::ofstream(existing) << "{\"old\": true}\n";
  refused(existing.string(), "old.json: exists; pass --force to replace it");
  EXPECT_EQ(Read(existing), "{\"old\": true}\n");

  std::vector<std::string> forced = RunArgs(log, existing.string(), false, 2);
  forced.push_back("--force");
  ASSERT_EQ(Wait(Spawn(forced, dir / "o.txt")), 0) << Read(dir / "o.txt");
  EXPECT_TRUE(Figures(existing).contains("A"));
  int backups = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir / ""))
    if (e.path().filename().string().starts_with("old.json.bak-")) {
      ++backups;
      EXPECT_EQ(Read(e.path()), "{\"old\": true}\n");
    }
  EXPECT_EQ(backups, 1);
}

// A report that cannot be written completely (file size limit: EFBIG, the
// same failure path as a full disk) gives a non-zero exit, a message, and no
// report at all, never a truncated one.
TEST(CalAxisTestApp, ReportWriteFailureLeavesNoReportAndFails) {
  TempDir dir;
  const std::string log = (dir / "run.jsonl").string(), report = (dir / "r.json").string();
  ASSERT_EQ(Wait(Spawn(RunArgs(log, (dir / "first.json").string(), false, 2), dir / "o.txt")), 0);
  const auto limit_file_size = [] {
    ::signal(SIGXFSZ, SIG_IGN);  // kept across exec: write() fails with EFBIG instead
    const rlimit small{1024, 1024};
    ::setrlimit(RLIMIT_FSIZE, &small);
  };
  EXPECT_EQ(Wait(Spawn({"--from-runlog", log, "-o", report}, dir / "o.txt", -1, limit_file_size)), 1);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("cannot write the report"));
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("--from-runlog " + log));
  for (const auto& e : std::filesystem::directory_iterator(dir / ""))
    EXPECT_EQ(e.path().filename().string().find("r.json"), std::string::npos) << e.path();
}

// A mounted file system of 64 kB filled up (needs root; skipped otherwise):
// the run completes, the report cannot be written (ENOSPC), exit non-zero,
// no truncated report, and the complete run log gives the report later.
TEST(CalAxisTestApp, FullDiskGivesNonZeroExitAndNoTruncatedReport) {
  TempDir dir;
  const auto disk = dir / "disk";
  std::filesystem::create_directories(disk);
  if (::geteuid() != 0 || std::system(("mount -t tmpfs -o size=64k tmpfs " + disk.string() +
                                       " 2>/dev/null").c_str()) != 0)
    GTEST_SKIP() << "cannot mount a small tmpfs";
  struct Unmount {
    std::filesystem::path p;
    ~Unmount() { (void)std::system(("umount " + p.string()).c_str()); }
  } unmount{disk};
  {
    std::ofstream fill(disk / "fill", std::ios::binary);
    const std::string block(4096, 'x');
    while (fill.write(block.data(), block.size()) && fill.flush()) {
    }
  }
  const std::string log = (dir / "run.jsonl").string(), report = (disk / "r.json").string();
  EXPECT_EQ(Wait(Spawn(RunArgs(log, report, false, 2), dir / "o.txt")), 1) << Read(dir / "o.txt");
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("No space left on device"));
  for (const auto& e : std::filesystem::directory_iterator(disk))
    EXPECT_EQ(e.path().filename(), "fill") << "left behind: " << e.path();
  std::filesystem::remove(disk / "fill");
  EXPECT_EQ(Wait(Spawn({"--report", log, "-o", report}, dir / "o.txt")), 0) << Read(dir / "o.txt");
}

// A --resume while the run still goes on is refused, naming the log and the
// pid of the run that holds it; the paused run then continues. At the pause
// prompt an empty line or a typo ("resmue": not a word, not a letter) asks
// again (stdin is a pipe).
TEST(CalAxisTestApp, SecondWriterIsRefusedAndPausePromptAsksAgain) {
  TempDir dir;
  const std::string log = (dir / "run.jsonl").string(), report = (dir / "r.json").string();
  int to_app[2];
  ASSERT_EQ(::pipe(to_app), 0);
  const pid_t first = Spawn(RunArgs(log, report, false, 2), dir / "first.txt", to_app[0]);
  ::close(to_app[0]);
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (CountLines(log) < 2 && std::chrono::steady_clock::now() < give_up)
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  ::kill(first, SIGINT);  // pause at the next checkpoint
  while (Read(dir / "first.txt").find("paused.") == std::string::npos &&
         std::chrono::steady_clock::now() < give_up)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ASSERT_THAT(Read(dir / "first.txt"), HasSubstr("paused. [r]esume or [a]bort?"));

  EXPECT_EQ(Wait(Spawn(RunArgs(log, (dir / "second.json").string(), true), dir / "second.txt")), 1);
  EXPECT_THAT(Read(dir / "second.txt"),
              HasSubstr("run log " + log + " is in use by another process (pid " +
                        std::to_string(first) + ")"));

  const std::string answers = "\nresmue\nr\n";
  ASSERT_EQ(::write(to_app[1], answers.data(), answers.size()), ssize_t(answers.size()));
  ::close(to_app[1]);
  ASSERT_EQ(Wait(first), 0) << Read(dir / "first.txt");
  const std::string out = Read(dir / "first.txt");
  size_t asked = 0;
  for (size_t at = out.find("paused."); at != std::string::npos; at = out.find("paused.", at + 1)) ++asked;
  EXPECT_EQ(asked, 3u) << out;
  EXPECT_THAT(out, HasSubstr("please answer resume or abort"));
  ExpectEachSampleOnce(log, 20);
  EXPECT_FALSE(std::filesystem::exists(dir / "second.json"));
  EXPECT_TRUE(Figures(report).contains("R"));
}

// With --resume the log fixes the protocol: a different --targets (or
// --cycles, --axis, --overrun) is refused, the same value accepted.
TEST(CalAxisTestApp, ResumeRefusesProtocolOptionsThatDifferFromTheLog) {
  TempDir dir;
  const std::string log = (dir / "run.jsonl").string();
  ASSERT_EQ(Wait(Spawn(RunArgs(log, (dir / "r.json").string(), false, 2), dir / "o.txt")), 0);
  const auto resume = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = RunArgs(log, (dir / "again.json").string(), true);
    a.insert(a.end(), extra.begin(), extra.end());
    return Wait(Spawn(a, dir / "o.txt"));
  };
  EXPECT_EQ(resume({"--targets", "7"}), 2);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("--targets 7 differs from the run log's 5"));
  EXPECT_EQ(resume({"--cycles", "3"}), 2);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("--cycles 3 differs from the run log's 2"));
  EXPECT_EQ(resume({"--axis", "needle_stage"}), 2);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("--axis needle_stage differs from the run log's phantom_stage"));
  EXPECT_EQ(resume({"--overrun", "3"}), 2);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("--overrun 3 differs from the run log's 2"));
  EXPECT_FALSE(std::filesystem::exists(dir / "again.json"));
  EXPECT_EQ(resume({"--targets", "5", "--cycles", "2", "--axis", "phantom_stage"}), 0) << Read(dir / "o.txt");
}

TEST(CalAxisTestApp, BadArgumentsAreNamedWithWhatThereIs) {
  TempDir dir;
  const auto run = [&](std::vector<std::string> a) {
    a.insert(a.end(), {"--runlog", (dir / "run.jsonl").string(), "-o", (dir / "r.json").string()});
    return Wait(Spawn(a, dir / "o.txt"));
  };
  EXPECT_EQ(run({"--bench", "sim-default", "--axis", "nope"}), 2);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("--axis nope: no such axis on this bench (there are: "
                                             "marker_rotary, needle_stage, phantom_stage)"));
  EXPECT_EQ(run({"--bench", "sim-default", "--axis", "phantom_stage", "--overrun", "60"}), 2);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("overrun 60 mm is outside the allowed range (0, 49.5) mm"));
  EXPECT_EQ(run({"--bench", (dir / "").string(), "--axis", "phantom_stage"}), 1);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("is a directory, not a bench file"));
  EXPECT_EQ(run({"--bench", "sim-defualt", "--axis", "phantom_stage"}), 1);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("ids: " + calbench::rigs::testing::ShippedBenchIds() + ";"));
  EXPECT_FALSE(std::filesystem::exists(dir / "run.jsonl"));
  // --report evaluates a log alone; a bench given with it would be ignored.
  EXPECT_EQ(Wait(Spawn({"--report", (dir / "run.jsonl").string(), "--bench", "sim-default", "-o",
                        (dir / "r.json").string()},
                       dir / "o.txt")),
            2);
  EXPECT_THAT(Read(dir / "o.txt"), HasSubstr("excludes"));
}

}  // namespace
}  // namespace calbench::rigs::testing
