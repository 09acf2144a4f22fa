#include "rigs/protocol/run_log.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>

#include "libcal/io/document_error.h"

namespace calbench::rigs {

namespace {

using nlohmann::json;

[[noreturn]] void Fail(const std::filesystem::path& p, const std::string& what) {
  throw RunLogError("run log " + p.string() + ": " + what + ": " + std::strerror(errno));
}

// The pid holding a flock on the file open as fd, from /proc/locks (Linux);
// nullopt when it cannot be told.
std::optional<long> FlockHolder(int fd) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) return std::nullopt;
  std::ifstream locks("/proc/locks");
  for (std::string line; std::getline(locks, line);) {
    // "1: FLOCK  ADVISORY  WRITE 1234 08:01:5678 0 EOF" (waiters have "->").
    std::istringstream in(line);
    std::string number, kind, mode, access, file;
    long pid = 0;
    if (!(in >> number >> kind >> mode >> access >> pid >> file) || kind != "FLOCK") continue;
    unsigned maj = 0, min = 0;
    unsigned long ino = 0;
    if (std::sscanf(file.c_str(), "%x:%x:%lu", &maj, &min, &ino) == 3 &&
        maj == major(st.st_dev) && min == minor(st.st_dev) && ino == st.st_ino)
      return pid;
  }
  return std::nullopt;
}

void Lock(int fd, const std::filesystem::path& path) {
  if (::flock(fd, LOCK_EX | LOCK_NB) == 0) return;
  const int error = errno;
  if (error != EWOULDBLOCK) {
    ::close(fd);
    errno = error;
    Fail(path, "cannot lock");
  }
  const std::optional<long> holder = FlockHolder(fd);
  ::close(fd);
  throw RunLogError("run log " + path.string() + " is in use by another process" +
                    (holder ? " (pid " + std::to_string(*holder) + ")" : "") +
                    ": one run log takes one writer; wait for that run to end or stop it, "
                    "then resume");
}

struct Field {
  const char* key;
  const char* expected;
  bool (*ok)(const json&);
};

bool IsStep(const json& v) { return v.is_number_unsigned(); }
bool IsString(const json& v) { return v.is_string(); }
bool IsNumber(const json& v) { return v.is_number(); }
bool IsObject(const json& v) { return v.is_object(); }
bool IsAny(const json&) { return true; }
bool IsStatus(const json& v) { return v == "completed" || v == "aborted" || v == "failed"; }
constexpr const char* kStep = "a step number, an integer >= 0";

// The first of `fields` that `o` lacks or holds with the wrong kind ("" if none).
std::string FieldProblem(const json& o, const std::string& what, std::initializer_list<Field> fields) {
  for (const Field& f : fields) {
    const auto it = o.find(f.key);
    if (it == o.end()) return what + ": \"" + f.key + "\" missing (expected " + f.expected + ")";
    if (!f.ok(*it))
      return what + ": \"" + f.key + "\" is " + DescribeValue(*it) + " (expected " + f.expected + ")";
  }
  return "";
}

// What is wrong with a record of the types listed in run_log.h ("" if nothing).
std::string RecordProblem(const json& r) {
  const auto type = r.find("type");
  if (type == r.end() || !type->is_string()) return "record without a \"type\" string";
  const std::string t = type->get<std::string>();
  const std::string what = t + " record";
  if (t == "start") {
    std::string p = FieldProblem(r, what, {{"bench_file", "a string", IsString},
                                           {"bench_sha256", "a string", IsString},
                                           {"protocol", "an object", IsObject}});
    if (p.empty())
      p = FieldProblem(r.at("protocol"), "start record: protocol",
                       {{"name", "a string", IsString},
                        {"parameters", "any value", IsAny},
                        {"steps", kStep, IsStep}});
    return p;
  }
  if (t == "resume") return FieldProblem(r, what, {{"from_step", kStep, IsStep}});
  if (t == "prompt") return FieldProblem(r, what, {{"step", kStep, IsStep}});
  if (t == "sample")
    return FieldProblem(r, what, {{"step", kStep, IsStep},
                                  {"device", "a string", IsString},
                                  {"axis", "a string", IsString},
                                  {"commanded", "a number", IsNumber},
                                  {"measured", "a number", IsNumber},
                                  {"tags", "an object", IsObject}});
  if (t == "stop")
    return FieldProblem(r, what, {{"status", "completed, aborted or failed", IsStatus},
                                  {"next_step", kStep, IsStep}});
  return "unknown record type \"" + t + "\" (start, resume, sample, prompt, stop)";
}

}  // namespace

std::string RunLogPlace(const std::filesystem::path& path, size_t line) {
  return "run log " + path.string() + ": line " + std::to_string(line);
}

RunLogWriter::RunLogWriter(std::filesystem::path path, bool create) : path_(std::move(path)) {
  const int flags = O_WRONLY | O_APPEND | O_CLOEXEC | (create ? O_CREAT | O_EXCL : 0);
  fd_ = ::open(path_.c_str(), flags, 0644);
  if (fd_ < 0) Fail(path_, create ? "cannot create" : "cannot open for appending");
  Lock(fd_, path_);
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
  if (std::filesystem::is_directory(path))
    throw RunLogError("run log " + path.string() + ": is a directory, not a run log");
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path, "cannot open");
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  RunLogContents c;
  size_t pos = 0;
  for (size_t line_no = 1; pos < text.size(); ++line_no) {
    const size_t nl = text.find('\n', pos);
    const bool last = nl == std::string::npos || nl + 1 == text.size();
    const std::string line = text.substr(pos, nl == std::string::npos ? std::string::npos : nl - pos);
    // The bounded parser (a hostile line cannot exhaust the stack); a line
    // it refuses is torn if it is the last one, and corruption otherwise.
    json j;
    std::string parse_error;
    try {
      j = ParseJsonText(line, RunLogPlace(path, line_no));
    } catch (const DocumentError& e) {
      parse_error = e.what();
    }
    const bool parsed = parse_error.empty();
    if (nl == std::string::npos || !parsed || !j.is_object()) {
      if (last) {
        c.torn_tail = true;
        break;
      }
      throw RunLogError(RunLogPlace(path, line_no) + ": not a JSON object (corrupt log)" +
                        (parsed ? "" : ": " + parse_error));
    }
    if (const std::string problem = RecordProblem(j); !problem.empty())
      throw RunLogError(RunLogPlace(path, line_no) + ": " + problem + " (corrupt log)");
    c.records.push_back(std::move(j));
    c.lines.push_back(line_no);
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
