#include "libcal/io/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <random>

#include "libcal/io/utc_time.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;

std::string ErrnoText(int error) { return std::strerror(error); }

[[noreturn]] void ThrowErrno(const fs::path& path, const std::string& what, int error) {
  throw FileWriteError(path, what + ": " + ErrnoText(error));
}

fs::path DirectoryOf(const fs::path& path) {
  const fs::path parent = path.parent_path();
  return parent.empty() ? fs::path(".") : parent;
}

// Removes the temporary file unless released; keeps every error path from
// leaving a stray copy of the new content behind.
class TempFile {
 public:
  explicit TempFile(fs::path path) : path_(std::move(path)) {}
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  ~TempFile() {
    if (!path_.empty()) ::unlink(path_.c_str());
  }
  const fs::path& path() const { return path_; }
  void Release() { path_.clear(); }

 private:
  fs::path path_;
};

// O_EXCL with a random name instead of mkstemp: mkstemp creates mode 0600,
// while open(..., 0666) applies the caller's umask like any other new file.
int CreateTemp(const fs::path& target, fs::path* temp_path) {
  std::random_device entropy;
  std::uniform_int_distribution<unsigned> hex(0, 15);
  for (int attempt = 0; attempt < 100; ++attempt) {
    std::string suffix;
    for (int i = 0; i < 12; ++i) suffix += "0123456789abcdef"[hex(entropy)];
    *temp_path = DirectoryOf(target) / ("." + target.filename().string() + ".tmp-" + suffix);
    const int fd = ::open(temp_path->c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0) return fd;
    if (errno != EEXIST) ThrowErrno(target, "cannot create temporary file " + temp_path->string(), errno);
  }
  throw FileWriteError(target, "cannot find a free temporary file name");
}

void WriteAllAndSync(int fd, std::string_view contents, const fs::path& target) {
  const char* data = contents.data();
  std::size_t left = contents.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, data, left);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int error = errno;
      ::close(fd);
      ThrowErrno(target, "write failed", error);
    }
    data += n;
    left -= std::size_t(n);
  }
  if (::fsync(fd) != 0) {
    const int error = errno;
    ::close(fd);
    ThrowErrno(target, "fsync failed", error);
  }
  // close can report a deferred write error (e.g. NFS quota).
  if (::close(fd) != 0) ThrowErrno(target, "close failed", errno);
}

void SyncDirectory(const fs::path& target) {
  const fs::path dir = DirectoryOf(target);
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) ThrowErrno(target, "cannot open directory " + dir.string() + " to fsync it", errno);
  const int rc = ::fsync(fd);
  const int error = errno;
  ::close(fd);
  if (rc != 0) ThrowErrno(target, "fsync of directory " + dir.string() + " failed", error);
}

// File systems without hard links (FAT, some FUSE and SMB mounts).
bool LinksUnsupported(int error) {
  return error == EPERM || error == EOPNOTSUPP || error == ENOSYS || error == EMLINK ||
         error == EXDEV;
}

[[noreturn]] void ThrowExists(const fs::path& path) {
  throw FileExistsError(path, "refusing to overwrite the existing file (use force to replace "
                              "it; the old file is then kept as " +
                                  path.filename().string() + ".bak-<UTC time>)");
}

// Publishes temp as path only if path does not exist yet.
void CommitNoReplace(const fs::path& temp, const fs::path& path) {
  if (::link(temp.c_str(), path.c_str()) == 0) {
    ::unlink(temp.c_str());
    return;
  }
  const int error = errno;
  if (error == EEXIST) ThrowExists(path);
  if (!LinksUnsupported(error)) ThrowErrno(path, "cannot create file", error);
  // No hard links: a (racy) existence check is the best available.
  if (fs::exists(fs::symlink_status(path))) ThrowExists(path);
  if (::rename(temp.c_str(), path.c_str()) != 0) ThrowErrno(path, "rename failed", errno);
}

// Keeps the current content of path under a fresh backup name.
fs::path KeepBackup(const fs::path& path, std::chrono::system_clock::time_point now) {
  const fs::path first = BackupPath(path, now);
  for (int n = 1; n < 1000; ++n) {
    const fs::path backup = n == 1 ? first : fs::path(first.string() + "-" + std::to_string(n));
    if (::link(path.c_str(), backup.c_str()) == 0) return backup;
    const int error = errno;
    if (error == EEXIST) continue;
    if (!LinksUnsupported(error)) ThrowErrno(path, "cannot create backup " + backup.string(), error);
    // Rename keeps the old content too, at the cost of a moment in which
    // path does not exist (never a moment with partial content).
    if (fs::exists(fs::symlink_status(backup))) continue;
    if (::rename(path.c_str(), backup.c_str()) != 0) {
      ThrowErrno(path, "cannot move old file to backup " + backup.string(), errno);
    }
    return backup;
  }
  throw FileWriteError(path, "cannot find a free backup file name");
}

}  // namespace

FileWriteError::FileWriteError(fs::path path, const std::string& message)
    : std::runtime_error(path.string() + ": " + message), path_(std::move(path)) {}

fs::path BackupPath(const fs::path& path, std::chrono::system_clock::time_point time) {
  return fs::path(path.string() + ".bak-" + FormatUtcCompact(time));
}

WriteResult WriteFileAtomically(const fs::path& path, std::string_view contents,
                                const WriteOptions& options) {
  if (path.filename().empty()) throw FileWriteError(path, "not a file path");
  const bool exists = fs::exists(fs::symlink_status(path));
  // Refuse before doing any work; CommitNoReplace re-checks atomically.
  if (exists && !options.force) ThrowExists(path);

  fs::path temp_path;
  const int fd = CreateTemp(path, &temp_path);
  TempFile temp(temp_path);
  WriteAllAndSync(fd, contents, path);
  if (options.before_rename) options.before_rename(temp.path());

  WriteResult result{path, std::nullopt};
  if (!options.force) {
    CommitNoReplace(temp.path(), path);
  } else {
    if (fs::exists(fs::symlink_status(path))) {
      const auto now = options.clock ? options.clock() : std::chrono::system_clock::now();
      result.backup = KeepBackup(path, now);
    }
    if (::rename(temp.path().c_str(), path.c_str()) != 0) ThrowErrno(path, "rename failed", errno);
  }
  temp.Release();
  SyncDirectory(path);
  return result;
}

}  // namespace calbench
