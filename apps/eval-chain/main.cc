// eval-chain: closed-chain accuracy evaluation (the marker paper's robot
// chain, the needle paper's pivot, stage-steps and grid tests).
//
//   eval-chain evaluate --protocol robot-chain|pivot|stage-steps|grid LOG -o EVAL.json
//                       [--report-dir DIR] [--folds 5] [--operator NAME] [--force]
//
// LOG is a recorded log, CSV or JSON (libcal/chain/chain_log.h describes
// the format: poses and tracker outputs per sample, with units and frame
// names); --protocol must match the protocol the log states. The figures
// are printed as the papers' tables (Table I of the marker paper, the
// needle paper's errors, ASTM F2554-style statistics, ISO 9283 AP/RP), and
// the evaluation document (a calibration document of kind
// "chain-evaluation") is written atomically; an existing one is replaced
// only with --force (kept as EVAL.json.bak-<UTC>). --report-dir also writes
// an HTML page with the figures (Figs. 20-21, Fig. 11's error map).
//
// Exit status: 0 written; 1 error (log, evaluation, document, report); 2 usage.
#include <CLI/CLI.hpp>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>

#include "apps/eval-chain/report_page.h"
#include "libcal/chain/chain_log.h"
#include "libcal/chain/evaluation.h"
#include "libcal/io/document_error.h"
#include "libcal/io/provenance.h"
#include "rigs/display/render_display.h"

namespace {

using namespace calbench;
namespace fs = std::filesystem;

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Options {
  std::string protocol, log, output, report_dir, operator_name;
  int folds = 5;
  bool force = false;
  std::vector<std::string> command_line;
};

// The tables as aligned text columns.
void PrintTable(const chain::FigureTable& t) {
  std::vector<size_t> width(t.header.size(), 0);
  for (size_t i = 0; i < t.header.size(); ++i) width[i] = t.header[i].size();
  for (const auto& row : t.rows)
    for (size_t i = 0; i < row.size() && i < width.size(); ++i) width[i] = std::max(width[i], row[i].size());
  std::printf("\n%s\n", t.caption.c_str());
  const auto line = [&](const std::vector<std::string>& cells) {
    for (size_t i = 0; i < cells.size(); ++i)
      std::printf(i == 0 ? "  %-*s" : "  %*s", int(width[i]), cells[i].c_str());
    std::printf("\n");
  };
  line(t.header);
  for (const auto& row : t.rows) line(row);
}

void CheckOutputPath(const fs::path& out, bool force) {
  const std::string name = "-o " + out.string();
  const fs::path dir = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  if (fs::is_directory(out)) throw UsageError(name + ": is a folder; give the evaluation document's file name");
  if (!fs::is_directory(dir)) throw UsageError(name + ": folder " + dir.string() + " does not exist");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw UsageError(name + ": cannot write in folder " + dir.string() + ": " + std::strerror(errno));
  if (fs::exists(fs::symlink_status(out)) && !force)
    throw UsageError(name + ": the file exists; pass --force to replace it (the old one is kept as " +
                     out.filename().string() + ".bak-<UTC time>)");
}

int Evaluate(const Options& o) {
  const auto protocol = chain::ParseChainProtocol(o.protocol);
  if (!protocol) throw UsageError("--protocol " + o.protocol + ": give robot-chain, pivot, stage-steps or grid");
  CheckOutputPath(o.output, o.force);
  std::optional<rigs::RenderDisplay> display;
  if (!o.report_dir.empty()) {
    try {
      report::CheckReportFolder(o.report_dir, o.force);
    } catch (const report::ReportFolderError& e) {
      throw UsageError("--report-dir " + std::string(e.what()));
    }
    display.emplace();
  }
  const chain::ChainLog log = chain::ReadChainLog(o.log);
  if (log.protocol != *protocol)
    throw UsageError("--protocol " + o.protocol + " but " + o.log + " records the " +
                     std::string(chain::ToString(log.protocol)) + " protocol: give --protocol " +
                     std::string(chain::ToString(log.protocol)) + " or the right log");
  std::printf("%s: %s protocol, %zu samples\n", o.log.c_str(), std::string(chain::ToString(log.protocol)).c_str(),
              log.size());
  for (const auto& [key, value] : log.conditions.items())
    std::printf("  test condition %s: %s\n", key.c_str(),
                value.is_string() ? value.get<std::string>().c_str() : value.dump().c_str());
  std::fflush(stdout);
  const chain::ChainEvaluation e = chain::EvaluateChainLog(log, {.folds = o.folds});
  for (const chain::FigureTable& t : chain::EvaluationTables(log, e)) PrintTable(t);
  if (e.robot) {
    const chain::ChainSolution& s = e.robot->preferred();
    if (!s.excluded_jumps.empty()) std::printf("\nexcluded as jumps: %zu sample(s)\n", s.excluded_jumps.size());
    if (!s.rejected_outliers.empty()) {
      std::printf("rejected as outliers:");
      for (int i : s.rejected_outliers) std::printf(" %d", i);
      std::printf("\n");
    }
    if (!e.robot->joint_unavailable.empty())
      std::printf("\njoint AX = ZB solve not run: %s\n", e.robot->joint_unavailable.c_str());
  }
  ProvenanceRequest req;
  req.tool = "eval-chain";
  req.operator_name = o.operator_name;
  req.inputs = {o.log};
  req.command_line = o.command_line;
  const CalibrationDocument doc = chain::MakeChainEvaluationDocument(log, e, MakeProvenance(req));
  const WriteResult w = WriteDocument(o.output, doc, {.force = o.force});
  std::printf("\nevaluation: %s\n", w.path.c_str());
  if (w.backup) std::printf("(the previous one is kept as %s)\n", w.backup->c_str());
  std::fflush(stdout);
  if (o.report_dir.empty()) return 0;
  try {
    const report::ReportWritten r = WriteChainReport(o.report_dir, log, e, o.force);
    std::printf("report page: %s\n", (r.dir / "index.html").c_str());
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "eval-chain: cannot write the report folder: %s\n(the evaluation %s is written)\n",
                 ex.what(), o.output.c_str());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"closed-chain accuracy evaluation (robot chain, pivot, stage steps, grid)"};
  app.require_subcommand(1);
  Options o;
  o.command_line = CommandLine(argc, argv);
  if (const char* user = std::getenv("USER")) o.operator_name = user;
  CLI::App* evaluate = app.add_subcommand("evaluate", "evaluate a recorded log (CSV or JSON)");
  evaluate->add_option("--protocol", o.protocol, "robot-chain, pivot, stage-steps or grid")->required();
  evaluate->add_option("log", o.log, "the recorded log (CSV or JSON)")->required();
  evaluate->add_option("-o,--output", o.output, "evaluation document to write (kind chain-evaluation)")->required();
  evaluate->add_option("--report-dir", o.report_dir, "also write an HTML report folder (absent or empty)");
  evaluate->add_option("--folds", o.folds, "k of the k-fold validation of the joint solve (0: none)")
      ->check(CLI::Range(0, 50));
  evaluate->add_option("--operator", o.operator_name, "operator for the provenance (default $USER)");
  evaluate->add_flag("--force", o.force, "replace an existing document or report folder (the old one is kept)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    return Evaluate(o);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "eval-chain: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval-chain: %s\n", e.what());
    return 1;
  }
}
