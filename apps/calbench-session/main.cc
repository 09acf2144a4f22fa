// calbench-session: the full simulated bench session (the main job).
#include <CLI/CLI.hpp>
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
  std::string only;
  ctx.fixtures_dir = CALBENCH_FIXTURES_DIR;
  app.add_option("--fixtures", ctx.fixtures_dir, "fixtures folder")->check(CLI::ExistingDirectory);
  app.add_option("--out", ctx.out_dir, "output folder (must not exist yet)")->required();
  app.add_option("--seed", ctx.seed, "seed of every simulated rig");
  app.add_option("--only", only, "run only the stage of this name");
  app.add_option("--operator", ctx.operator_name, "operator name for provenance");
  CLI11_PARSE(app, argc, argv);
  if (ctx.operator_name.empty()) {
    const char* user = std::getenv("USER");
    ctx.operator_name = user ? user : "unknown";
  }
  ctx.command_line = JoinArgs(argc, argv);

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
  bool all_ok = true;
  for (const Stage& stage : AllStages()) {
    if (!only.empty() && stage.name != only) continue;
    std::cout << "== " << stage.name << ": " << stage.description << "\n" << std::flush;
    const auto start = std::chrono::steady_clock::now();
    StageResult r;
    try {
      r = stage.run(ctx);
    } catch (const std::exception& e) {
      r.ok = false;
      r.lines.push_back(std::string("FAILED: ") + e.what());
    }
    r.name = stage.name;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    r.numbers["elapsed_s"] = seconds;
    for (const auto& line : r.lines) std::cout << "   " << line << "\n";
    std::cout << "   -> " << (r.ok ? "ok" : "FAILED") << " (" << seconds << " s)\n";
    all_ok = all_ok && r.ok;
    results.push_back(std::move(r));
  }
  const auto report = WriteReport(ctx, results);
  std::cout << "report: " << report.string() << "\n";
  return all_ok ? 0 : 1;
}
