// Crash-safe file replacement.
//
// A calibration file is what a tracker uses to place a needle tip in a
// patient; a half-written or silently overwritten file is a safety problem.
// WriteFileAtomically therefore guarantees that after any crash the path
// holds either the complete old content or the complete new content, and
// that an existing file is only replaced on request, with the old content
// kept next to it.
#pragma once

#include <chrono>
#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace calbench {

// Writing a file failed; what() names the path and the system error.
class FileWriteError : public std::runtime_error {
 public:
  FileWriteError(std::filesystem::path path, const std::string& message);
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// The target exists and WriteOptions::force was not set.
class FileExistsError : public FileWriteError {
 public:
  using FileWriteError::FileWriteError;
};

struct WriteOptions {
  // Replace an existing file. The old file is first kept (by hard link, or
  // by rename where links are unsupported) as "<name>.bak-YYYYmmddTHHMMSSZ"
  // (UTC; "-2", "-3", ... appended if that name is taken), so it is never
  // lost.
  bool force = false;

  // Test hook for the crash window: called with the temporary file's path
  // after the new content is written and fsynced, before anything is
  // renamed. If it throws, the temporary file is removed, the target is
  // untouched and the exception propagates. Leave empty in production.
  std::function<void(const std::filesystem::path& temp_path)> before_rename;

  // Source of the backup time stamp; empty means system_clock::now().
  std::function<std::chrono::system_clock::time_point()> clock;
};

struct WriteResult {
  std::filesystem::path path;
  // Where the previous content was kept (only when force replaced a file).
  std::optional<std::filesystem::path> backup;
};

// Writes contents to path atomically:
//
//   1. write a temporary file ".<name>.tmp-<random>" in the same directory
//      (same file system, so the final rename is atomic; the leading dot and
//      the suffix mean a leftover after a crash is never mistaken for the
//      real file),
//   2. fsync it,
//   3. WriteOptions::before_rename,
//   4. without force: link it to path, which fails atomically if path
//      exists (no check-then-write race); with force: keep the old file as
//      the backup, then rename over path,
//   5. fsync the directory so the rename itself is durable.
//
// Throws FileExistsError (without force, path exists) or FileWriteError,
// both naming the path; the temporary file is removed on every error.
WriteResult WriteFileAtomically(const std::filesystem::path& path, std::string_view contents,
                                const WriteOptions& options = {});

// The backup name WriteFileAtomically uses first: "<path>.bak-<compact UTC>".
std::filesystem::path BackupPath(const std::filesystem::path& path,
                                 std::chrono::system_clock::time_point time);

}  // namespace calbench
