#include "apps/calbench-session/seeds.h"

#include <stdexcept>
#include <string>

#include "libcal/io/atomic_file.h"
#include "libcal/io/document_error.h"
#include "libcal/io/json_format.h"

namespace calbench::session {
namespace {

constexpr std::uint64_t kSeedStride = 1000;

void Reseed(nlohmann::json* value, const std::string& pointer, std::uint64_t session_seed,
            nlohmann::json* seeds) {
  if (value->is_array()) {
    for (std::size_t i = 0; i < value->size(); ++i) {
      Reseed(&(*value)[i], pointer + "/" + std::to_string(i), session_seed, seeds);
    }
    return;
  }
  if (!value->is_object()) return;
  for (auto& [key, member] : value->items()) {
    const std::string where = pointer + "/" + EscapePointerToken(key);
    if (key != "seed") {
      Reseed(&member, where, session_seed, seeds);
      continue;
    }
    if (!member.is_number_unsigned()) {
      throw std::runtime_error("bench " + where + ": a seed must be an integer >= 0, got " +
                               DescribeValue(member));
    }
    member = member.get<std::uint64_t>() + kSeedStride * (session_seed - 1);
    (*seeds)[where] = member;
  }
}

}  // namespace

nlohmann::json ReseedBench(nlohmann::json bench, std::uint64_t session_seed, nlohmann::json* seeds) {
  Reseed(&bench, "", session_seed, seeds);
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
