// Append-only run log: one JSON object per line (JSON Lines), each record
// written with a single write() and fsync()ed before the call returns, so a
// crash loses at most the record being written. Record types:
//   start   bench SHA-256, tool version, devices, calibration ids, operator,
//           protocol name/parameters/length
//   resume  a later process continued the run from step `from_step`
//   sample  one acquired measurement (step index, timestamps, values)
//   prompt  an operator confirmation (step index)
//   stop    exit status: completed | aborted | failed (+ message)
// The reader checks each record's fields and names the file and line of the
// first one that is wrong. One writer at a time: RunLogWriter holds an
// exclusive lock on the log (flock) for as long as it exists.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace calbench::rigs {

class RunLogError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class RunLogWriter {
 public:
  // Opens for appending; creates the file when `create` (fails if it exists,
  // so a run never overwrites another), else it must exist. Throws
  // RunLogError naming the log (and the holder's pid when the system tells
  // it) if another writer holds it.
  RunLogWriter(std::filesystem::path path, bool create);
  ~RunLogWriter();
  RunLogWriter(const RunLogWriter&) = delete;
  RunLogWriter& operator=(const RunLogWriter&) = delete;

  // Appends the record and fsyncs. Throws RunLogError on I/O failure.
  void append(const nlohmann::json& record);
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

struct RunLogContents {
  std::vector<nlohmann::json> records;
  std::vector<size_t> lines;  // line number (from 1) of each record
  bool torn_tail = false;  // a partial last line (crash mid-write) was found
  size_t good_bytes = 0;   // length of the valid prefix
};

// Reads every complete record. A last line without its newline, or one that
// does not parse, is a torn write from a crash: it is reported and left out.
// Any other unparsable line, and a record whose type or fields are not those
// listed above, is corruption and throws RunLogError naming the file and
// line and what is wrong.
RunLogContents ReadRunLog(const std::filesystem::path& path);

// "run log FILE: line N", how every message about one record starts.
std::string RunLogPlace(const std::filesystem::path& path, size_t line);

// ReadRunLog, then truncates a torn tail so that appending continues on a
// clean line boundary (the only time the log is ever shortened).
RunLogContents RepairRunLog(const std::filesystem::path& path);

}  // namespace calbench::rigs
