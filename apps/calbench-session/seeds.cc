#include "apps/calbench-session/seeds.h"

#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/io/atomic_file.h"
#include "libcal/io/document_error.h"
#include "libcal/io/json_format.h"

namespace calbench::session {
namespace {

constexpr std::uint64_t kSeedStride = 1000;

// The JSON Pointers of every member named "seed", found by the project's
// non-recursive walker.
std::vector<std::string> SeedPointers(const nlohmann::json& bench) {
  std::vector<std::string> pointers;
  ForEachJsonValue(bench, [&](const std::vector<std::string>& path, const nlohmann::json&) {
    if (path.empty() || path.back() != "seed") return true;
    pointers.push_back(ToJsonPointer(path));
    return false;
  });
  return pointers;
}

}  // namespace

nlohmann::json ReseedBench(nlohmann::json bench, std::uint64_t session_seed, nlohmann::json* seeds) {
  for (const std::string& pointer : SeedPointers(bench)) {
    nlohmann::json& member = bench[nlohmann::json::json_pointer(pointer)];
    if (!member.is_number_unsigned()) {
      throw std::runtime_error("bench " + pointer + ": a seed must be an integer >= 0, got " +
                               DescribeValue(member));
    }
    member = member.get<std::uint64_t>() + kSeedStride * (session_seed - 1);
    (*seeds)[pointer] = member;
  }
  return bench;
}

std::filesystem::path WriteSeededBench(const std::filesystem::path& shipped,
                                       const std::filesystem::path& out_file,
                                       std::uint64_t session_seed, nlohmann::json* seeds) {
  (*seeds)["bench"] = shipped.filename().string();
  const nlohmann::json bench = ReseedBench(ReadJsonFile(shipped.string()), session_seed, seeds);
  WriteFileAtomically(out_file, FormatJson(bench));
  return out_file;
}

}  // namespace calbench::session
