#include "rigs/protocol/run_log.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace calbench::rigs {

namespace {
[[noreturn]] void Fail(const std::filesystem::path& p, const std::string& what) {
  throw RunLogError("run log " + p.string() + ": " + what + ": " + std::strerror(errno));
}
}  // namespace

RunLogWriter::RunLogWriter(std::filesystem::path path, bool create) : path_(std::move(path)) {
  const int flags = O_WRONLY | O_APPEND | O_CLOEXEC | (create ? O_CREAT | O_EXCL : 0);
  fd_ = ::open(path_.c_str(), flags, 0644);
  if (fd_ < 0) Fail(path_, create ? "cannot create" : "cannot open for appending");
  if (create) {
    // Make the new directory entry durable too.
    const int dir = ::open(path_.parent_path().empty() ? "." : path_.parent_path().c_str(),
                           O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dir >= 0) {
      ::fsync(dir);
      ::close(dir);
    }
  }
}

RunLogWriter::~RunLogWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void RunLogWriter::append(const nlohmann::json& record) {
  const std::string line = record.dump() + "\n";
  size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) Fail(path_, "write failed");
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd_) != 0) Fail(path_, "fsync failed");
}

RunLogContents ReadRunLog(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path, "cannot open");
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  RunLogContents c;
  size_t pos = 0;
  for (int line_no = 1; pos < text.size(); ++line_no) {
    const size_t nl = text.find('\n', pos);
    const bool last = nl == std::string::npos || nl + 1 == text.size();
    const std::string line = text.substr(pos, nl == std::string::npos ? std::string::npos : nl - pos);
    nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (nl == std::string::npos || j.is_discarded() || !j.is_object()) {
      if (last) {
        c.torn_tail = true;
        break;
      }
      throw RunLogError("run log " + path.string() + ": line " + std::to_string(line_no) +
                        " is not a JSON object (corrupt log)");
    }
    c.records.push_back(std::move(j));
    pos = nl + 1;
    c.good_bytes = pos;
  }
  return c;
}

RunLogContents RepairRunLog(const std::filesystem::path& path) {
  RunLogContents c = ReadRunLog(path);
  if (c.torn_tail && ::truncate(path.c_str(), static_cast<off_t>(c.good_bytes)) != 0)
    Fail(path, "cannot drop the torn last line");
  return c;
}

}  // namespace calbench::rigs
