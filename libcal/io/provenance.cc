#include "libcal/io/provenance.h"

#include <unistd.h>

#include <array>

#include "libcal/io/sha256.h"
#include "libcal/io/utc_time.h"

namespace calbench {

std::string ProvenanceRequest::CalbenchVersion() { return CALBENCH_VERSION; }

std::string BuildGitHash() { return CALBENCH_GIT_HASH; }

std::string LocalHostName() {
  std::array<char, 256> name{};
  if (::gethostname(name.data(), name.size() - 1) != 0) return "unknown";
  return name.data();
}

std::vector<std::string> CommandLine(int argc, const char* const* argv) {
  std::vector<std::string> out;
  for (int i = 0; i < argc; ++i) out.emplace_back(argv[i] ? argv[i] : "");
  return out;
}

Provenance MakeProvenance(const ProvenanceRequest& request,
                          std::chrono::system_clock::time_point now) {
  Provenance p;
  p.tool = request.tool;
  p.tool_version = request.tool_version;
  p.git_hash = BuildGitHash();
  p.utc_time = FormatUtcIso8601(now);
  p.operator_name = request.operator_name;
  p.host = LocalHostName();
  for (const std::filesystem::path& input : request.inputs) {
    p.inputs.push_back({input.string(), Sha256File(input)});
  }
  p.fixture_ids = request.fixture_ids;
  p.command_line = request.command_line;
  return p;
}

std::vector<InputFile> ChangedInputs(const Provenance& provenance) {
  std::vector<InputFile> changed;
  for (const InputFile& input : provenance.inputs) {
    try {
      if (Sha256File(input.path) != input.sha256) changed.push_back(input);
    } catch (const FileReadError&) {
      changed.push_back(input);
    }
  }
  return changed;
}

}  // namespace calbench
