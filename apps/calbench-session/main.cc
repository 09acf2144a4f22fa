// calbench-session: the full simulated bench session (the main job).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <iostream>

#include "apps/calbench-session/report.h"
#include "apps/calbench-session/session.h"

namespace {

std::string JoinArgs(int argc, char** argv) {
  std::string s;
  for (int i = 0; i < argc; ++i) s += (i ? " " : "") + std::string(argv[i]);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace calbench::session;
  CLI::App app{"calbench-session: runs every calibration and accuracy protocol against the "
               "simulated bench and writes calibration documents and a report"};
  Context ctx;
  std::vector<std::string> only;
  ctx.fixtures_dir = CALBENCH_FIXTURES_DIR;
  app.add_option("--fixtures", ctx.fixtures_dir, "fixtures folder")->check(CLI::ExistingDirectory);
  app.add_option("--out", ctx.out_dir, "output folder (must not exist yet)")->required();
  app.add_option("--seed", ctx.seed,
                 "seed of every simulated rig (1 .. 1000000, default 1): the camera stage's poses "
                 "and sensor noise, and every seed of the mirror and axis benches (1 keeps the "
                 "shipped bench files' seeds)")
      ->check(CLI::Range(std::uint64_t(1), std::uint64_t(1000000)));
  std::string stage_names;
  for (const Stage& s : AllStages()) stage_names += (stage_names.empty() ? "" : ", ") + s.name;
  app.add_option("--only", only, "run only these stages (comma-separated: " + stage_names + ")")
      ->delimiter(',');
  app.add_option("--operator", ctx.operator_name, "operator name for provenance");
  CLI11_PARSE(app, argc, argv);
  if (ctx.operator_name.empty()) {
    const char* user = std::getenv("USER");
    ctx.operator_name = user ? user : "unknown";
  }
  ctx.command_line = JoinArgs(argc, argv);

  // Checked before anything is created: a typo must not give an empty
  // report and exit 0.
  std::vector<Stage> stages;
  try {
    stages = SelectStages(AllStages(), only);
  } catch (const std::invalid_argument& e) {
    std::cerr << "calbench-session: --only: " << e.what() << "; nothing run\n";
    return 2;
  }
  std::vector<std::string> not_run;
  for (const Stage& s : AllStages()) {
    if (std::none_of(stages.begin(), stages.end(), [&](const Stage& t) { return t.name == s.name; })) {
      not_run.push_back(s.name);
    }
  }

  std::error_code ec;
  if (std::filesystem::exists(ctx.out_dir)) {
    std::cerr << "calbench-session: " << ctx.out_dir.string()
              << " exists already; choose a new --out folder (older sessions are never "
                 "overwritten)\n";
    return 2;
  }
  std::filesystem::create_directories(ctx.out_dir, ec);
  if (ec) {
    std::cerr << "calbench-session: cannot create " << ctx.out_dir.string() << ": "
              << ec.message() << "\n";
    return 2;
  }

  std::vector<StageResult> results;
  for (const Stage& stage : stages) {
    std::cout << "== " << stage.name << ": " << stage.description << "\n" << std::flush;
    const auto start = std::chrono::steady_clock::now();
    StageResult r;
    try {
      r = stage.run(ctx);
    } catch (const std::exception& e) {
      r.failures.push_back(e.what());
    }
    r.name = stage.name;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    r.numbers["elapsed_s"] = seconds;
    for (const auto& f : r.failures) std::cout << "   FAILED: " << f << "\n";
    for (const Goal& g : r.goals) {
      std::cout << "   " << g.figure << ": " << g.measured << " " << g.unit << " (goal "
                << g.GoalText() << ") " << (g.ok() ? "ok" : "FAIL") << "\n";
    }
    for (const auto& w : r.warnings) std::cout << "   warning: " << w << "\n";
    for (const auto& line : r.lines) std::cout << "   " << line << "\n";
    std::cout << "   -> " << (r.ok() ? "ok" : "FAIL") << " (" << seconds << " s)\n" << std::flush;
    results.push_back(std::move(r));
  }
  const auto report = WriteReport(ctx, results, not_run);
  std::cout << "report: " << report.string() << "\n";
  return AllOk(results) ? 0 : 1;
}
