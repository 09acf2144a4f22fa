// eval-chain: closed-chain accuracy evaluation (the marker paper's robot
// chain, the needle paper's pivot, stage-steps and grid tests), of a live
// run or of a recorded log.
//
//   eval-chain run --protocol P --bench FILE --run-dir DIR -o EVAL.json
//                  [--camera MODEL --camera-to-transducer DOC --image-to-transducer DOC
//                   --marker-shape DOC] [--resume] [--report-dir DIR] [--force]
//                  [--set key=value ...] [--folds 5] [--operator NAME] [--fixtures DIR]
//   eval-chain evaluate --protocol P LOG -o EVAL.json [--budget RUN-EVAL.json]
//                       [--report-dir DIR] [--folds 5] [--operator NAME] [--force]
//
// run drives the protocol on the bench (rigs/protocol/chain_run.h), printing
// its progress, into DIR (run.jsonl, chain-log.csv; a twin's truth.json),
// then evaluates the run's log exactly as evaluate evaluates a recorded one
// (one function, EvaluateAndWrite), with the run's error budget: each
// calibration's covariance propagated to the measured point, beside the
// measured error. A failed or aborted run keeps every sample recorded (DIR's
// chain-log.csv: evaluable, or continued with --resume) and writes no
// evaluation.
//
// LOG is a recorded log, CSV or JSON (libcal/chain/chain_log.h describes
// the format: poses and tracker outputs per sample, with units and frame
// names); --protocol must match the protocol the log states. A recorded log
// has no error budget unless --budget gives a live run's evaluation
// document. The figures are printed as the papers' tables (Table I of the
// marker paper, the needle paper's errors, ASTM F2554-style statistics, ISO
// 9283 AP/RP), and the evaluation document (a calibration document of kind
// "chain-evaluation") is written atomically; an existing one is replaced
// only with --force (kept as EVAL.json.bak-<UTC>). --report-dir also writes
// an HTML page with the figures (Figs. 20-21, Fig. 11's error map, the
// error budget).
//
// Progress and errors as every calbench tool (apps/common/app.h): Ctrl-C
// stops a run at its next checkpoint, keeping every sample for --resume,
// and stops before the evaluation is written (exit 130); a closed stdout
// stops the work, nothing written (exit 1).
//
// Exit status: 0 written; 1 error (log, evaluation, document, report);
// 2 usage; 3 the live run failed (its samples are kept); 130 Ctrl-C.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>

#include "apps/common/app.h"
#include "apps/eval-chain/live_run.h"
#include "apps/eval-chain/report_page.h"
#include "libcal/chain/chain_log.h"
#include "libcal/chain/evaluation.h"
#include "libcal/io/atomic_file.h"
#include "libcal/io/document_error.h"
#include "libcal/io/json_format.h"
#include "libcal/io/provenance.h"
#include "rigs/display/render_display.h"
#include "rigs/protocol/bench.h"

namespace {

using namespace calbench;
using app::Say;
using app::UsageError;
namespace fs = std::filesystem;

struct Options {
  std::string protocol, log, output, report_dir, operator_name, budget;
  int folds = 5;
  bool force = false;
  std::vector<std::string> command_line;
  // run
  std::string bench, run_dir, fixtures = CALBENCH_FIXTURES_DIR;
  rigs::ChainCalibrations calibrations;
  std::vector<std::string> settings;
  bool resume = false;
};

// The tables as aligned text columns.
void PrintTable(const chain::FigureTable& t) {
  std::vector<size_t> width(t.header.size(), 0);
  for (size_t i = 0; i < t.header.size(); ++i) width[i] = t.header[i].size();
  for (const auto& row : t.rows)
    for (size_t i = 0; i < row.size() && i < width.size(); ++i) width[i] = std::max(width[i], row[i].size());
  Say("\n" + t.caption);
  const auto line = [&](const std::vector<std::string>& cells) {
    std::string text;
    for (size_t i = 0; i < cells.size(); ++i) {
      const std::string pad(i < width.size() && cells[i].size() < width[i] ? width[i] - cells[i].size() : 0, ' ');
      text += "  " + (i == 0 ? cells[i] + pad : pad + cells[i]);
    }
    Say(text);
  };
  line(t.header);
  for (const auto& row : t.rows) line(row);
}

chain::ChainProtocol ProtocolOption(const Options& o) {
  const auto protocol = chain::ParseChainProtocol(o.protocol);
  if (!protocol) throw UsageError("--protocol " + o.protocol + ": give robot-chain, pivot, stage-steps or grid");
  return *protocol;
}

// Checked before anything is read or run: the document's path and the
// report folder (and, for it, a display).
std::optional<rigs::RenderDisplay> CheckOutputs(const Options& o) {
  app::CheckOutputFile("-o", o.output, o.force);
  return app::PrepareReportFolder(o.report_dir, o.force, "--report-dir");
}

// The one evaluation of both modes: a recorded log and a live run's log go
// through the same figures, tables, document and report page.
int EvaluateAndWrite(const Options& o, const chain::ChainLog& log, std::optional<chain::ErrorBudget> budget,
                     const std::vector<fs::path>& inputs) {
  Say(log.source + ": " + std::string(chain::ToString(log.protocol)) + " protocol, " + std::to_string(log.size()) +
      " samples");
  for (const auto& [key, value] : log.conditions.items())
    Say("  test condition " + key + ": " + (value.is_string() ? value.get<std::string>() : value.dump()));
  const chain::ChainEvaluation e = chain::EvaluateChainLog(log, {.folds = o.folds, .budget = std::move(budget)});
  for (const chain::FigureTable& t : chain::EvaluationTables(log, e)) PrintTable(t);
  if (!e.budget) Say("\n" + std::string(chain::kNoBudgetReason));
  if (e.robot) {
    const chain::ChainSolution& s = e.robot->preferred();
    if (!s.excluded_jumps.empty()) Say("\nexcluded as jumps: " + std::to_string(s.excluded_jumps.size()) + " sample(s)");
    if (!s.rejected_outliers.empty()) {
      std::string rejected = "rejected as outliers:";
      for (int i : s.rejected_outliers) rejected += " " + std::to_string(i);
      Say(rejected);
    }
    if (!e.robot->joint_unavailable.empty()) Say("\njoint AX = ZB solve not run: " + e.robot->joint_unavailable);
  }
  ProvenanceRequest req;
  req.tool = "eval-chain";
  req.operator_name = o.operator_name;
  req.inputs = inputs;
  req.command_line = o.command_line;
  const CalibrationDocument doc = chain::MakeChainEvaluationDocument(log, e, MakeProvenance(req));
  app::StopIfInterrupted("before the evaluation was written: nothing written");
  const WriteResult w = WriteDocument(o.output, doc, {.force = o.force});
  Say("\nevaluation: " + w.path.string());
  if (w.backup) Say("(the previous one is kept as " + w.backup->string() + ")");
  if (o.report_dir.empty()) return 0;
  const bool written = app::WriteReport(
      "eval-chain", [&] { return WriteChainReport(o.report_dir, log, e, o.force); },
      "the evaluation " + o.output + " is written");
  return written ? 0 : 1;
}

int Evaluate(const Options& o) {
  const chain::ChainProtocol protocol = ProtocolOption(o);
  const std::optional<rigs::RenderDisplay> display = CheckOutputs(o);
  const chain::ChainLog log = chain::ReadChainLog(o.log);
  if (log.protocol != protocol)
    throw UsageError("--protocol " + o.protocol + " but " + o.log + " records the " +
                     std::string(chain::ToString(log.protocol)) + " protocol: give --protocol " +
                     std::string(chain::ToString(log.protocol)) + " or the right log");
  std::optional<chain::ErrorBudget> budget;
  std::vector<fs::path> inputs = {o.log};
  if (!o.budget.empty()) {
    const CalibrationDocument run = ReadDocument(o.budget);
    if (run.kind != DocumentKind::kChainEvaluation)
      throw UsageError("--budget " + o.budget + ": not a chain-evaluation document; give a live run's (eval-chain run -o)");
    budget = chain::ErrorBudgetFromJson(run.results.value("error_budget", nlohmann::json()), "--budget " + o.budget);
    inputs.push_back(o.budget);
  }
  return EvaluateAndWrite(o, log, std::move(budget), inputs);
}

// Runs the protocol live, then evaluates its log as evaluate would.
int Run(const Options& o) {
  const chain::ChainProtocol protocol = ProtocolOption(o);
  const evalchain::LiveProtocol* live = evalchain::FindLiveProtocol(protocol);
  if (!live)
    throw UsageError("--protocol " + o.protocol + ": this build cannot run it live yet; evaluate a recorded log "
                     "with eval-chain evaluate --protocol " + o.protocol + " LOG");
  const std::optional<rigs::RenderDisplay> display = CheckOutputs(o);
  rigs::ChainRunRequest request;
  try {
    request.bench_file = rigs::ResolveBenchFile(o.bench, o.fixtures);
  } catch (const rigs::BenchError& e) {
    throw UsageError("--bench " + std::string(e.what()));
  }
  if (!fs::is_regular_file(request.bench_file))
    throw UsageError("--bench " + o.bench + ": no such file (" + request.bench_file.string() + ")");
  request.fixtures_root = o.fixtures;
  request.run_dir = o.run_dir;
  request.resume = o.resume;
  request.calibrations = o.calibrations;
  request.operator_name = o.operator_name;
  std::vector<fs::path> inputs = {request.bench_file};
  try {
    for (const std::string& note : evalchain::CheckCalibrations(*live, o.calibrations)) Say("note: " + note);
    rigs::CheckRunFolder(o.run_dir, o.resume);
    request.parameters = evalchain::ParseSettings(o.settings);
  } catch (const evalchain::RunArgumentError& e) {
    throw UsageError(e.what());
  } catch (const rigs::ProtocolError& e) {
    throw UsageError("--run-dir " + std::string(e.what()));
  }
  for (evalchain::Calibration c : live->needs) inputs.push_back(evalchain::PathOf(o.calibrations, c));
  for (const auto& [c, without] : live->optional)
    if (!evalchain::PathOf(o.calibrations, c).empty()) inputs.push_back(evalchain::PathOf(o.calibrations, c));
  request.progress = Say;
  rigs::RunControl control;  // on_pause unset: a pause (Ctrl-C) aborts
  request.control = &control;
  const app::PauseRunOnInterrupt pause(control.pause_requested);
  Say(std::string(o.resume ? "continuing" : "running") + " the " + o.protocol + " protocol on " +
      request.bench_file.string() + " into " + o.run_dir + " (Ctrl-C stops it, keeping every sample)");
  const rigs::ChainRunResult result = live->run(request);
  if (!result.truth.empty())  // the twin's truth, for tests and the session: never an input
    WriteFileAtomically(fs::path(o.run_dir) / "truth.json", FormatJson(result.truth),
                        {.force = fs::exists(fs::path(o.run_dir) / "truth.json")});
  if (result.run.status != rigs::RunStatus::completed) {
    const std::string kept =
        result.log.size() == 0
            ? "no sample was recorded before it; continue with --resume"
            : std::to_string(result.log.size()) + " sample(s) recorded so far are kept in " +
                  result.chain_log_file.string() + ": continue with --resume, or evaluate them with eval-chain "
                  "evaluate --protocol " + o.protocol + " " + result.chain_log_file.string();
    if (result.run.status == rigs::RunStatus::aborted)
      app::StopIfInterrupted("during the " + o.protocol + " run, at step " + std::to_string(result.run.next_step) +
                             ": " + kept + "; no evaluation was written");
    std::fprintf(stderr, "eval-chain: the %s run %s at step %zu: %s\n%s; no evaluation was written\n",
                 o.protocol.c_str(), rigs::ToString(result.run.status), result.run.next_step,
                 result.run.message.c_str(), kept.c_str());
    return 3;
  }
  Say("run completed: " + std::to_string(result.log.size()) + " samples in " + result.chain_log_file.string());
  if (!result.budget) Say("note: the protocol gave no error budget");
  return EvaluateAndWrite(o, result.log, result.budget, inputs);
}

void AddCommonOptions(CLI::App* c, Options& o) {
  c->add_option("--protocol", o.protocol, "robot-chain, pivot, stage-steps or grid")->required();
  c->add_option("-o,--output", o.output, "evaluation document to write (kind chain-evaluation)")->required();
  c->add_option("--report-dir", o.report_dir, "also write an HTML report folder (absent or empty)");
  c->add_option("--folds", o.folds, "k of the k-fold validation of the joint solve (0: none)")->check(CLI::Range(0, 50));
  c->add_option("--operator", o.operator_name, "operator for the provenance (default $USER)");
  c->add_flag("--force", o.force, "replace an existing document or report folder (the old one is kept)");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"closed-chain accuracy evaluation (robot chain, pivot, stage steps, grid)"};
  app.require_subcommand(1);
  Options o;
  o.command_line = CommandLine(argc, argv);
  if (const char* user = std::getenv("USER")) o.operator_name = user;
  CLI::App* run = app.add_subcommand("run", "run a protocol live on a bench, then evaluate its log");
  AddCommonOptions(run, o);
  run->add_option("--bench", o.bench, "bench file (or a fixtures/benches id) with the protocol's section")->required();
  run->add_option("--run-dir", o.run_dir, "folder of the run (run.jsonl, chain-log.csv)")->required();
  run->add_option("--camera", o.calibrations.camera_intrinsics, "the tracking camera's model (cal-intrinsics)");
  run->add_option("--camera-to-transducer", o.calibrations.camera_to_transducer, "cal-mirror's document");
  run->add_option("--image-to-transducer", o.calibrations.image_to_transducer, "cal-wedge's document");
  run->add_option("--marker-shape", o.calibrations.marker_shape, "cal-marker calibrate's document");
  run->add_flag("--resume", o.resume, "continue the run recorded in --run-dir");
  run->add_option("--set", o.settings, "override a protocol parameter of the bench: key=value (repeatable)");
  run->add_option("--fixtures", o.fixtures, "fixtures folder (devices, benches)")->check(CLI::ExistingDirectory);
  CLI::App* evaluate = app.add_subcommand("evaluate", "evaluate a recorded log (CSV or JSON)");
  AddCommonOptions(evaluate, o);
  evaluate->add_option("log", o.log, "the recorded log (CSV or JSON)")->required();
  evaluate->add_option("--budget", o.budget, "take the error budget from a live run's evaluation document");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return app::RunReportingErrors("eval-chain", [&] { return run->parsed() ? Run(o) : Evaluate(o); });
}
