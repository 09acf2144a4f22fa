// All-or-none commit and the output-path checks of cal-intrinsics
// (apps/cal-intrinsics/outputs.cc, compiled into this test).
#include "apps/cal-intrinsics/outputs.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "tests/apps/cal-intrinsics/run_app.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;

fs::path Fresh(const std::string& name) { return apptest::FreshDir("cal_intrinsics_outputs", name); }

using apptest::Slurp;

std::size_t Entries(const fs::path& d) {
  return std::size_t(std::distance(fs::directory_iterator(d), fs::directory_iterator()));
}

TEST(CalIntrinsicsOutputs, AFailedCommitRemovesTheOutputsWrittenBefore) {
  const fs::path d = Fresh("remove");
  const std::vector<RenderedOutput> outputs = {
      {(d / "a.json").string(), "a"}, {(d / "b.yaml").string(), "b"},
      {(d / "gone" / "c.yaml").string(), "c"}};
  try {
    CommitAll(outputs, {});
    FAIL() << "the third write succeeded";
  } catch (const FileWriteError& e) {
    EXPECT_NE(std::string(e.what()).find("taken back"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gone"), std::string::npos) << e.what();
  }
  EXPECT_EQ(Entries(d), 0u);  // no output, no temporary file
}

TEST(CalIntrinsicsOutputs, AFailedForcedCommitRestoresTheOldContent) {
  const fs::path d = Fresh("restore");
  std::ofstream(d / "a.json") << "old a";
  WriteOptions force;
  force.force = true;
  EXPECT_THROW(CommitAll({{(d / "a.json").string(), "new a"}, {(d / "gone" / "b").string(), "b"}}, force),
               FileWriteError);
  EXPECT_EQ(Slurp(d / "a.json"), "old a");
  EXPECT_EQ(Entries(d), 1u);  // the backup went back in place
}

TEST(CalIntrinsicsOutputs, AllCommittedWhenEveryWriteSucceeds) {
  const fs::path d = Fresh("all");
  const auto written = CommitAll({{(d / "a").string(), "1"}, {(d / "b").string(), "2"}}, {});
  EXPECT_EQ(written.size(), 2u);
  EXPECT_EQ(Slurp(d / "a"), "1");
  EXPECT_EQ(Slurp(d / "b"), "2");
}

TEST(CalIntrinsicsOutputs, PathChecksNameOptionAndPath) {
  const fs::path d = Fresh("checks");
  std::ofstream(d / "exists.json") << "x";
  auto error = [](const std::vector<OutputPath>& o, bool force) -> std::string {
    try {
      CheckOutputPaths(o, force);
    } catch (const OutputPathError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(error({{"-o", (d / "new.json").string()}, {"--cameramodel", ""}}, false), "");
  EXPECT_NE(error({{"-o", (d / "exists.json").string()}}, false).find("exists; pass --force"), std::string::npos);
  EXPECT_EQ(error({{"-o", (d / "exists.json").string()}}, true), "");
  EXPECT_NE(error({{"--opencv-yaml", (d / "exists.json" / "x").string()}}, false).find("is not a folder"),
            std::string::npos);
  EXPECT_NE(error({{"-o", d.string()}}, true).find("-o " + d.string() + ": is a directory"), std::string::npos);
  fs::create_symlink(d / "nowhere", d / "dangling");
  EXPECT_NE(error({{"-o", (d / "dangling").string()}}, false).find("exists"), std::string::npos);
}

TEST(CalIntrinsicsOutputs, Utf8CheckAndPrintableForm) {
  EXPECT_TRUE(IsUtf8("caf\xc3\xa9.json"));
  EXPECT_FALSE(IsUtf8("caf\xe9.json"));
  EXPECT_FALSE(IsUtf8("\xc0\xaf"));  // overlong '/'
  EXPECT_EQ(Printable("caf\xe9.json"), "caf\\xe9.json");
  EXPECT_EQ(Printable("caf\xc3\xa9"), "caf\xc3\xa9");
}

}  // namespace
}  // namespace calbench
