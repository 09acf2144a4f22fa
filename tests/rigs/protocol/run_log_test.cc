#include "rigs/protocol/run_log.h"

#include <gtest/gtest.h>

#include <fstream>

#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {
namespace {

TEST(RunLog, AppendsOneParsableLinePerRecord) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  {
    RunLogWriter log(path, true);
    log.append({{"type", "start"}});
    log.append({{"type", "sample"}, {"step", 3}});
  }
  EXPECT_THROW(RunLogWriter(path, true), RunLogError);  // never overwrite a run
  {
    RunLogWriter log(path, false);
    log.append({{"type", "stop"}});
  }
  const RunLogContents c = ReadRunLog(path);
  ASSERT_EQ(c.records.size(), 3u);
  EXPECT_EQ(c.records[1]["step"], 3);
  EXPECT_FALSE(c.torn_tail);
  EXPECT_EQ(c.good_bytes, std::filesystem::file_size(path));
}

TEST(RunLog, TornLastLineIsDetectedDroppedAndTruncated) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  {
    RunLogWriter log(path, true);
    log.append({{"type", "start"}});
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
  std::ofstream(path) << "{\"type\":\"start\"}\n{\"type\":\n";
  const RunLogContents c = ReadRunLog(path);
  EXPECT_TRUE(c.torn_tail);
  EXPECT_EQ(c.records.size(), 1u);
}

TEST(RunLog, CorruptionBeforeTheEndIsAnErrorNamingFileAndLine) {
  TempDir dir;
  const auto path = dir / "run.jsonl";
  std::ofstream(path) << "{\"type\":\"start\"}\ngarbage\n{\"type\":\"stop\"}\n";
  try {
    ReadRunLog(path);
    FAIL();
  } catch (const RunLogError& e) {
    EXPECT_NE(std::string(e.what()).find("run.jsonl: line 2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace calbench::rigs::testing
