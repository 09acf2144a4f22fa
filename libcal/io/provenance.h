// Filling the provenance record of a calibration document.
#pragma once

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "libcal/io/calibration_document.h"

namespace calbench {

// What the calling tool knows; MakeProvenance adds the rest.
struct ProvenanceRequest {
  std::string tool;                                 // e.g. "calbench-intrinsics"
  std::string tool_version = CalbenchVersion();     // defaults to this build
  std::string operator_name;                        // who ran it (apps ask or use $USER)
  std::vector<std::filesystem::path> inputs;        // files to hash
  std::vector<std::string> fixture_ids;
  std::vector<std::string> command_line;            // see CommandLine()

  static std::string CalbenchVersion();
};

// A Provenance with utc_time = now (ISO-8601 UTC), git_hash = the revision
// this library was built from, host = this machine's name, and every input
// hashed with Sha256File (throws FileReadError naming an unreadable input:
// a record must not claim an input it could not verify).
Provenance MakeProvenance(const ProvenanceRequest& request,
                          std::chrono::system_clock::time_point now =
                              std::chrono::system_clock::now());

// argv as a vector, for ProvenanceRequest::command_line.
std::vector<std::string> CommandLine(int argc, const char* const* argv);

// The git revision CMake found at configure time ("unknown" outside git).
std::string BuildGitHash();

// gethostname(), or "unknown" if it fails.
std::string LocalHostName();

// Inputs of provenance whose current SHA-256 differs from the recorded one
// (or that cannot be read), e.g. to warn that a document is stale.
std::vector<InputFile> ChangedInputs(const Provenance& provenance);

}  // namespace calbench
