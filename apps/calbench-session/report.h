#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "apps/calbench-session/session.h"

namespace calbench::session {

// The session's verdict: at least one stage ran and every stage is ok.
bool AllOk(const std::vector<StageResult>& results);

// Writes report.md (for people) and report.json (for scripts) into
// ctx.out_dir; returns the path of report.md. Both give, per stage, ok or
// FAIL and every goal with its measured figure, from the same StageResult.
// not_run: the stages --only left out.
std::filesystem::path WriteReport(const Context& ctx, const std::vector<StageResult>& results,
                                  const std::vector<std::string>& not_run = {});

}  // namespace calbench::session
