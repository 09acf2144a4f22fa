#include "rigs/protocol/run_log.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {
namespace {

using ::testing::HasSubstr;

// Minimal records of each type, as the runner writes them.
nlohmann::json Start() {
  return {{"type", "start"},
          {"bench_file", "b.json"},
          {"bench_sha256", "abc"},
          {"protocol", {{"name", "p"}, {"parameters", nlohmann::json::object()}, {"steps", 4}}}};
}
nlohmann::json Sample(int step) {
  return {{"type", "sample"}, {"step", step}, {"device", "laser"}, {"axis", "x"},
          {"commanded", 1.0}, {"measured", 1.001}, {"tags", nlohmann::json::object()}};
}
nlohmann::json Stop() { return {{"type", "stop"}, {"status", "completed"}, {"next_step", 4}}; }

std::string ReadError(const std::filesystem::path& path) {
  try {
    ReadRunLog(path);
  } catch (const RunLogError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(RunLog, AppendsOneParsableLinePerRecord) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  {
    RunLogWriter log(path, true);
    log.append(Start());
    log.append(Sample(3));
  }
  EXPECT_THROW(RunLogWriter(path, true), RunLogError);  // never overwrite a run
  {
    RunLogWriter log(path, false);
    log.append(Stop());
  }
  const RunLogContents c = ReadRunLog(path);
  ASSERT_EQ(c.records.size(), 3u);
  EXPECT_EQ(c.records[1]["step"], 3);
  EXPECT_EQ(c.lines, (std::vector<size_t>{1, 2, 3}));
  EXPECT_FALSE(c.torn_tail);
  EXPECT_EQ(c.good_bytes, std::filesystem::file_size(path));
}

TEST(RunLog, TornLastLineIsDetectedDroppedAndTruncated) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  {
    RunLogWriter log(path, true);
    log.append(Start());
  }
  const auto good = std::filesystem::file_size(path);
  std::ofstream(path, std::ios::app) << R"({"type":"sample","st)";  // crash mid-write
  RunLogContents c = ReadRunLog(path);
  EXPECT_TRUE(c.torn_tail);
  EXPECT_EQ(c.records.size(), 1u);
  EXPECT_GT(std::filesystem::file_size(path), good);  // reading does not modify
  c = RepairRunLog(path);
  EXPECT_EQ(std::filesystem::file_size(path), good);
  EXPECT_FALSE(ReadRunLog(path).torn_tail);
}

TEST(RunLog, CompleteButUnparsableLastLineCountsAsTorn) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  std::ofstream(path) << Start().dump() << "\n{\"type\":\n";
  const RunLogContents c = ReadRunLog(path);
  EXPECT_TRUE(c.torn_tail);
  EXPECT_EQ(c.records.size(), 1u);
}

TEST(RunLog, CorruptionBeforeTheEndIsAnErrorNamingFileAndLine) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  std::ofstream(path) << Start().dump() << "\ngarbage\n" << Stop().dump() << "\n";
  EXPECT_THAT(ReadError(path), HasSubstr("run.jsonl: line 2: not a JSON object"));
}

// A hostile line (nested 100,000 deep) is refused by the bounded parser
// before anything recursive sees it, and named by file and line.
TEST(RunLog, DeeplyNestedLineIsCorruptionNotACrash) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  std::ofstream(path) << Start().dump() << "\n" << deep << "\n" << Stop().dump() << "\n";
  const std::string e = ReadError(path);
  EXPECT_THAT(e, HasSubstr("run.jsonl: line 2: not a JSON object (corrupt log)"));
  EXPECT_THAT(e, HasSubstr("nest"));
}

// A record that parses but lacks what its type needs is named by file and
// line with what is wrong (a nlohmann "key 'step' not found" said neither).
TEST(RunLog, RecordWithMissingOrWrongFieldIsNamedByFileLineAndField) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  const auto write = [&](const nlohmann::json& bad) {
    std::ofstream(path) << Start().dump() << "\n" << Sample(1).dump() << "\n" << bad.dump() << "\n"
                        << Stop().dump() << "\n";
    return ReadError(path);
  };
  nlohmann::json no_step = Sample(2);
  no_step.erase("step");
  EXPECT_THAT(write(no_step), HasSubstr("run.jsonl: line 3: sample record: \"step\" missing (expected "
                                        "a step number, an integer >= 0)"));
  nlohmann::json text_measured = Sample(2);
  text_measured["measured"] = "1.2";
  EXPECT_THAT(write(text_measured),
              HasSubstr("line 3: sample record: \"measured\" is string \"1.2\" (expected a number)"));
  EXPECT_THAT(write({{"type", "stop"}, {"status", "done"}, {"next_step", 4}}),
              HasSubstr("line 3: stop record: \"status\" is string \"done\" (expected completed, aborted or failed)"));
  EXPECT_THAT(write({{"type", "prompt"}, {"step", -1}}), HasSubstr("line 3: prompt record: \"step\" is integer -1"));
  EXPECT_THAT(write({{"type", "sampel"}}), HasSubstr("line 3: unknown record type \"sampel\""));
  EXPECT_THAT(write({{"step", 2}}), HasSubstr("line 3: record without a \"type\""));
  nlohmann::json start = Start();
  start["protocol"].erase("steps");
  std::ofstream(path) << start.dump() << "\n";
  EXPECT_THAT(ReadError(path), HasSubstr("line 1: start record: protocol: \"steps\" missing"));
}

TEST(RunLog, DirectoryIsNamedAsNotARunLog) {
  TempDir dir;
  EXPECT_THAT(ReadError(dir / ""), HasSubstr("is a directory, not a run log"));
}

// One writer per log: a second one (a --resume while the run still goes on)
// is refused, naming the log and the pid that holds it; the lock ends with
// the writer.
TEST(RunLog, SecondWriterIsRefusedNamingLogAndHolderPid) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  {
    RunLogWriter first(path, true);
    first.append(Start());
    try {
      RunLogWriter second(path, false);
      FAIL() << "second writer accepted";
    } catch (const RunLogError& e) {
      EXPECT_THAT(e.what(), HasSubstr("run log " + path.string() + " is in use by another process (pid " +
                                      std::to_string(::getpid()) + ")"));
    }
  }
  RunLogWriter again(path, false);  // released
  again.append(Stop());
  EXPECT_EQ(ReadRunLog(path).records.size(), 2u);
}

}  // namespace
}  // namespace calbench::rigs::testing
