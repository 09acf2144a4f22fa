#include "apps/calbench-session/report.h"

#include <cstdio>
#include <sstream>

#include "libcal/io/atomic_file.h"
#include "libcal/io/json_format.h"

namespace calbench::session {
namespace {

std::string Measured(const Goal& g) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g %s", g.measured, g.unit.c_str());
  return buf;
}

const char* Verdict(bool ok) { return ok ? "ok" : "FAIL"; }

nlohmann::json GoalJson(const Goal& g) {
  static const char* bounds[] = {"below", "at_least", "above"};
  return {{"figure", g.figure}, {"unit", g.unit},        {"measured", g.measured},
          {"bound", bounds[int(g.bound)]}, {"limit", g.limit}, {"goal", g.GoalText()},
          {"ok", g.ok()}};
}

std::string Relative(const std::filesystem::path& f, const Context& ctx) {
  return std::filesystem::relative(f, ctx.out_dir).string();
}

void StageMarkdown(const Context& ctx, const StageResult& r, std::ostream& md) {
  md << "## " << r.name << ": " << Verdict(r.ok()) << "\n\n";
  for (const auto& f : r.failures) md << "- FAILED: " << f << "\n";
  if (r.goals.empty() && r.failures.empty()) md << "- FAILED: the stage measured nothing\n";
  if (!r.goals.empty()) {
    md << (r.failures.empty() ? "" : "\n") << "| figure | measured | goal | verdict |\n"
       << "| --- | --- | --- | --- |\n";
    for (const Goal& g : r.goals) {
      md << "| " << g.figure << " | " << Measured(g) << " | " << g.GoalText() << " | "
         << Verdict(g.ok()) << " |\n";
    }
    md << "\n";
  }
  for (const auto& w : r.warnings) md << "- warning: " << w << "\n";
  for (const auto& line : r.lines) md << "- " << line << "\n";
  if (!r.seeds.empty()) md << "- seeds (from --seed " << ctx.seed << "): `" << r.seeds.dump() << "`\n";
  for (const auto& f : r.files) md << "- file: `" << Relative(f, ctx) << "`\n";
  md << "\n";
}

nlohmann::json StageJson(const Context& ctx, const StageResult& r) {
  nlohmann::json s;
  s["name"] = r.name;
  s["ok"] = r.ok();
  s["goals"] = nlohmann::json::array();
  for (const Goal& g : r.goals) s["goals"].push_back(GoalJson(g));
  s["failures"] = r.failures;
  s["warnings"] = r.warnings;
  s["numbers"] = r.numbers;
  s["seeds"] = r.seeds;
  s["files"] = nlohmann::json::array();
  for (const auto& f : r.files) s["files"].push_back(Relative(f, ctx));
  return s;
}

}  // namespace

bool AllOk(const std::vector<StageResult>& results) {
  for (const StageResult& r : results) {
    if (!r.ok()) return false;
  }
  return !results.empty();
}

std::filesystem::path WriteReport(const Context& ctx, const std::vector<StageResult>& results,
                                  const std::vector<std::string>& not_run) {
  nlohmann::json j;
  j["tool"] = "calbench-session";
  j["version"] = CALBENCH_VERSION;
  j["git_hash"] = CALBENCH_GIT_HASH;
  j["seed"] = ctx.seed;
  j["operator"] = ctx.operator_name;
  j["command_line"] = ctx.command_line;
  j["ok"] = AllOk(results);
  j["stages_not_run"] = not_run;
  j["stages"] = nlohmann::json::array();
  std::ostringstream md;
  md << "# calbench simulated bench session\n\n"
     << "calbench " << CALBENCH_VERSION << " (" << CALBENCH_GIT_HASH << "), seed " << ctx.seed
     << ", operator " << ctx.operator_name << "\n\n";
  std::string failed;
  for (const StageResult& r : results) {
    if (!r.ok()) failed += (failed.empty() ? "" : ", ") + r.name;
  }
  md << "verdict: **" << Verdict(AllOk(results)) << "**"
     << (failed.empty() ? "" : " (missed: " + failed + ")") << "\n\n";
  if (!not_run.empty()) {
    md << "stages not run (--only): ";
    for (std::size_t i = 0; i < not_run.size(); ++i) md << (i ? ", " : "") << not_run[i];
    md << "\n\n";
  }
  for (const StageResult& r : results) {
    StageMarkdown(ctx, r, md);
    j["stages"].push_back(StageJson(ctx, r));
  }
  WriteFileAtomically(ctx.out_dir / "report.json", FormatJson(j));
  WriteFileAtomically(ctx.out_dir / "report.md", md.str());
  return ctx.out_dir / "report.md";
}

}  // namespace calbench::session
