#pragma once

#include <filesystem>
#include <vector>

#include "apps/calbench-session/session.h"

namespace calbench::session {

// Writes report.md (for people) and report.json (for scripts) into
// ctx.out_dir; returns the path of report.md.
std::filesystem::path WriteReport(const Context& ctx, const std::vector<StageResult>& results);

}  // namespace calbench::session
