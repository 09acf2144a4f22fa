// cal-intrinsics' outputs: checked before any detection or solve, then
// written all or none.
//
// A run that detects and solves for minutes must not fail at its end on a
// typo in an output path, and must not leave half its outputs behind: the
// paths are checked first (CheckOutputPaths), every output is rendered in
// memory after the solve, and only then are they committed (CommitAll),
// each atomically; if one commit fails, the ones already written in this
// run are taken back.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/io/atomic_file.h"

namespace calbench {

// An output path that cannot be written; what() names the option and path.
class OutputPathError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct OutputPath {
  std::string option;  // "-o", "--cameramodel", ... (for messages)
  std::string path;    // empty: not requested
};

// Throws OutputPathError for the first output whose folder is missing, not
// a folder or not writable, that is a directory (or not a regular file),
// that exists without force, or that names the same file as another.
void CheckOutputPaths(const std::vector<OutputPath>& outputs, bool force);

struct RenderedOutput {
  std::string path;
  std::string contents;
};

// Writes every output with WriteFileAtomically (same force rule). If a
// write fails, the outputs written before it are removed again - or, where
// force replaced a file, its old content is put back from the backup - and
// the error is rethrown as FileWriteError naming the failed path and
// saying that nothing was kept.
std::vector<WriteResult> CommitAll(const std::vector<RenderedOutput>& outputs,
                                   const WriteOptions& options);

// Valid UTF-8 (what a JSON document can record), and a printable form of
// any byte string (invalid bytes as \xNN) for messages.
bool IsUtf8(const std::string& text);
std::string Printable(const std::string& text);

}  // namespace calbench
