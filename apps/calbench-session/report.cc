#include "apps/calbench-session/report.h"

#include <fstream>

#include "libcal/io/utc_time.h"

namespace calbench::session {

std::filesystem::path WriteReport(const Context& ctx, const std::vector<StageResult>& results) {
  nlohmann::json j;
  j["tool"] = "calbench-session";
  j["version"] = CALBENCH_VERSION;
  j["git_hash"] = CALBENCH_GIT_HASH;
  j["seed"] = ctx.seed;
  j["operator"] = ctx.operator_name;
  j["command_line"] = ctx.command_line;
  j["stages"] = nlohmann::json::array();
  std::ofstream md(ctx.out_dir / "report.md");
  md << "# calbench simulated bench session\n\n"
     << "calbench " << CALBENCH_VERSION << " (" << CALBENCH_GIT_HASH << "), seed " << ctx.seed
     << ", operator " << ctx.operator_name << "\n\n";
  for (const StageResult& r : results) {
    md << "## " << r.name << (r.ok ? "" : " — FAILED") << "\n\n";
    for (const auto& line : r.lines) md << "- " << line << "\n";
    for (const auto& f : r.files) {
      md << "- file: `" << std::filesystem::relative(f, ctx.out_dir).string() << "`\n";
    }
    md << "\n";
    nlohmann::json s;
    s["name"] = r.name;
    s["ok"] = r.ok;
    s["numbers"] = r.numbers;
    s["files"] = nlohmann::json::array();
    for (const auto& f : r.files) s["files"].push_back(std::filesystem::relative(f, ctx.out_dir).string());
    j["stages"].push_back(s);
  }
  std::ofstream(ctx.out_dir / "report.json") << j.dump(2) << "\n";
  return ctx.out_dir / "report.md";
}

}  // namespace calbench::session
