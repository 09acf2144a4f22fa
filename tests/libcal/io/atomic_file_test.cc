#include "libcal/io/atomic_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include "tests/libcal/io/test_util.h"

namespace calbench {
namespace {

using ::calbench::testing::ReadFile;
using ::calbench::testing::TempDir;
using ::calbench::testing::WriteFile;
using ::testing::HasSubstr;
using ::testing::StartsWith;
namespace fs = std::filesystem;

// 2026-12-13T02:47:10Z
const std::chrono::system_clock::time_point kFixedTime{std::chrono::seconds(1797130030)};

WriteOptions Forced() {
  WriteOptions options;
  options.force = true;
  options.clock = [] { return kFixedTime; };
  return options;
}

TEST(AtomicFile, WritesNewFileAndLeavesNoTemporary) {
  TempDir dir;
  const WriteResult result = WriteFileAtomically(dir / "a.json", "new content\n");
  EXPECT_EQ(ReadFile(dir / "a.json"), "new content\n");
  EXPECT_EQ(result.path, dir / "a.json");
  EXPECT_FALSE(result.backup);
  EXPECT_EQ(dir.List(), std::set<std::string>{"a.json"});
}

TEST(AtomicFile, WritesEmptyAndBinaryContent) {
  TempDir dir;
  WriteFileAtomically(dir / "empty", "");
  EXPECT_EQ(ReadFile(dir / "empty"), "");
  const std::string binary("\0\x01\xff\n\r", 5);
  WriteFileAtomically(dir / "bin", binary);
  EXPECT_EQ(ReadFile(dir / "bin"), binary);
}

TEST(AtomicFile, RefusesExistingFileWithoutForce) {
  TempDir dir;
  WriteFile(dir / "a.json", "old");
  try {
    WriteFileAtomically(dir / "a.json", "new");
    FAIL() << "existing file was replaced";
  } catch (const FileExistsError& e) {
    EXPECT_EQ(e.path(), dir / "a.json");
    EXPECT_THAT(e.what(), StartsWith((dir / "a.json").string() + ": refusing to overwrite"));
  }
  EXPECT_EQ(ReadFile(dir / "a.json"), "old");
  EXPECT_EQ(dir.List(), std::set<std::string>{"a.json"});
}

TEST(AtomicFile, RefusesFileThatAppearsDuringTheWrite) {
  // Another process creates the file after our existence check: the commit
  // (link, which fails on an existing name) must still refuse, not clobber.
  TempDir dir;
  WriteOptions options;
  options.before_rename = [&](const fs::path&) { WriteFile(dir / "a.json", "theirs"); };
  EXPECT_THROW(WriteFileAtomically(dir / "a.json", "ours", options), FileExistsError);
  EXPECT_EQ(ReadFile(dir / "a.json"), "theirs");
  EXPECT_EQ(dir.List(), std::set<std::string>{"a.json"});
}

TEST(AtomicFile, ForceKeepsOldContentAsTimestampedBackup) {
  TempDir dir;
  WriteFile(dir / "a.json", "old");
  const WriteResult result = WriteFileAtomically(dir / "a.json", "new", Forced());
  EXPECT_EQ(ReadFile(dir / "a.json"), "new");
  ASSERT_TRUE(result.backup);
  EXPECT_EQ(*result.backup, dir / "a.json.bak-20261213T024710Z");
  EXPECT_EQ(*result.backup, BackupPath(dir / "a.json", kFixedTime));
  EXPECT_EQ(ReadFile(*result.backup), "old");
  EXPECT_EQ(dir.List(), (std::set<std::string>{"a.json", "a.json.bak-20261213T024710Z"}));
}

TEST(AtomicFile, ForceNeverOverwritesAnEarlierBackup) {
  TempDir dir;
  WriteFile(dir / "a.json", "v1");
  WriteFileAtomically(dir / "a.json", "v2", Forced());
  const WriteResult second = WriteFileAtomically(dir / "a.json", "v3", Forced());  // same second
  ASSERT_TRUE(second.backup);
  EXPECT_EQ(second.backup->filename(), "a.json.bak-20261213T024710Z-2");
  EXPECT_EQ(ReadFile(dir / "a.json.bak-20261213T024710Z"), "v1");
  EXPECT_EQ(ReadFile(*second.backup), "v2");
  EXPECT_EQ(ReadFile(dir / "a.json"), "v3");
}

TEST(AtomicFile, ForceOnNewFileMakesNoBackup) {
  TempDir dir;
  const WriteResult result = WriteFileAtomically(dir / "a.json", "new", Forced());
  EXPECT_FALSE(result.backup);
  EXPECT_EQ(dir.List(), std::set<std::string>{"a.json"});
}

TEST(AtomicFile, HookSeesCompleteTemporaryNextToTarget) {
  TempDir dir;
  WriteFile(dir / "a.json", "old");
  fs::path seen;
  WriteOptions options = Forced();
  options.before_rename = [&](const fs::path& temp) {
    seen = temp;
    EXPECT_EQ(ReadFile(temp), "complete new content");  // already written and synced
    EXPECT_EQ(ReadFile(dir / "a.json"), "old");         // target not yet touched
  };
  WriteFileAtomically(dir / "a.json", "complete new content", options);
  EXPECT_EQ(seen.parent_path(), dir.path());
  EXPECT_THAT(seen.filename().string(), StartsWith(".a.json.tmp-"));
  EXPECT_FALSE(fs::exists(seen));
}

TEST(AtomicFile, FailureBeforeRenameKeepsOldFileAndRemovesTemporary) {
  TempDir dir;
  WriteFile(dir / "a.json", "old");
  for (bool force : {false, true}) {
    WriteOptions options = Forced();
    options.force = force;
    options.before_rename = [](const fs::path&) { throw std::runtime_error("power cut"); };
    EXPECT_THROW(WriteFileAtomically(dir / "b.json", "new", options), std::runtime_error);
    EXPECT_FALSE(fs::exists(dir / "b.json"));
  }
  WriteOptions options = Forced();
  options.before_rename = [](const fs::path&) { throw std::runtime_error("power cut"); };
  EXPECT_THROW(WriteFileAtomically(dir / "a.json", "new", options), std::runtime_error);
  EXPECT_EQ(ReadFile(dir / "a.json"), "old");
  EXPECT_EQ(dir.List(), std::set<std::string>{"a.json"});
}

// A real crash: the process dies inside the window, so no destructor or
// catch block runs. The old file must be intact and the leftover temporary
// must not look like the real file.
TEST(AtomicFileDeathTest, ProcessKilledBetweenWriteAndRenameKeepsOldFile) {
  // "fast" forks at EXPECT_EXIT, so the child writes into this very
  // directory ("threadsafe" would re-run the test in a fresh TempDir).
  GTEST_FLAG_SET(death_test_style, "fast");
  TempDir dir;
  WriteFile(dir / "a.json", "old");
  WriteOptions options = Forced();
  options.before_rename = [](const fs::path&) { ::_exit(42); };
  EXPECT_EXIT(WriteFileAtomically(dir / "a.json", "new", options), ::testing::ExitedWithCode(42), "");
  EXPECT_EQ(ReadFile(dir / "a.json"), "old");
  // Exactly one leftover: proves the child died inside the window, here.
  const std::set<std::string> names = dir.List();
  ASSERT_EQ(names.size(), 2u);
  for (const std::string& name : names) {
    if (name == "a.json") continue;
    EXPECT_THAT(name, StartsWith(".a.json.tmp-")) << "unexpected file " << name;
    EXPECT_EQ(ReadFile(dir / name), "new");  // the complete new data, recoverable by hand
  }
  // The next write is not confused by the leftover.
  WriteFileAtomically(dir / "a.json", "newer", Forced());
  EXPECT_EQ(ReadFile(dir / "a.json"), "newer");
}

TEST(AtomicFile, MissingDirectoryIsAnErrorNamingThePath) {
  TempDir dir;
  try {
    WriteFileAtomically(dir / "no" / "such" / "a.json", "x");
    FAIL();
  } catch (const FileWriteError& e) {
    EXPECT_THAT(e.what(), HasSubstr((dir / "no" / "such" / "a.json").string()));
  }
}

TEST(AtomicFile, NewFileGetsUmaskPermissionsNotTempfile0600) {
  TempDir dir;
  const mode_t old_mask = ::umask(022);
  WriteFileAtomically(dir / "a.json", "x");
  ::umask(old_mask);
  struct stat st {};
  ASSERT_EQ(::stat((dir / "a.json").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0644u);
}

TEST(AtomicFile, RejectsDirectoryPath) {
  EXPECT_THROW(WriteFileAtomically("/tmp/", "x"), FileWriteError);
}

}  // namespace
}  // namespace calbench
