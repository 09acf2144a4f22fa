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
// Exit status: 0 written; 1 error (log, evaluation, document, report);
// 2 usage; 3 the live run failed or was aborted (its samples are kept).
#include <CLI/CLI.hpp>
#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>

#include "apps/cal-intrinsics/outputs.h"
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
namespace fs = std::filesystem;

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The live run did not complete (exit 3).
class RunNotCompleted : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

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

// Ctrl-C during a run: the runner stops at its next checkpoint (aborted,
// every sample kept); a second one kills the program. The handler only
// sets an atomic flag.
calbench::rigs::RunControl* g_interrupted_run = nullptr;
extern "C" void OnInterrupt(int) {
  if (g_interrupted_run) g_interrupted_run->pause_requested = true;
}

void AbortOnInterrupt(calbench::rigs::RunControl& control) {
  g_interrupted_run = &control;
  struct sigaction action {};
  action.sa_handler = OnInterrupt;
  action.sa_flags = SA_RESETHAND;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
}

void Say(const std::string& text) {
  std::printf("%s\n", text.c_str());
  std::fflush(stdout);
}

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

chain::ChainProtocol ProtocolOption(const Options& o) {
  const auto protocol = chain::ParseChainProtocol(o.protocol);
  if (!protocol) throw UsageError("--protocol " + o.protocol + ": give robot-chain, pivot, stage-steps or grid");
  return *protocol;
}

// Checked before anything is read or run: the document's path and the
// report folder (and, for it, a display).
void CheckOutputs(const Options& o, std::optional<rigs::RenderDisplay>& display) {
  try {
    CheckOutputPaths({{"-o", o.output}}, o.force);
  } catch (const OutputPathError& e) {
    throw UsageError(e.what());
  }
  if (o.report_dir.empty()) return;
  try {
    report::CheckReportFolder(o.report_dir, o.force);
  } catch (const report::ReportFolderError& e) {
    throw UsageError("--report-dir " + std::string(e.what()));
  }
  display.emplace();
}

// The one evaluation of both modes: a recorded log and a live run's log go
// through the same figures, tables, document and report page.
int EvaluateAndWrite(const Options& o, const chain::ChainLog& log, std::optional<chain::ErrorBudget> budget,
                     const std::vector<fs::path>& inputs) {
  std::printf("%s: %s protocol, %zu samples\n", log.source.c_str(), std::string(chain::ToString(log.protocol)).c_str(),
              log.size());
  for (const auto& [key, value] : log.conditions.items())
    std::printf("  test condition %s: %s\n", key.c_str(),
                value.is_string() ? value.get<std::string>().c_str() : value.dump().c_str());
  std::fflush(stdout);
  const chain::ChainEvaluation e = chain::EvaluateChainLog(log, {.folds = o.folds, .budget = std::move(budget)});
  for (const chain::FigureTable& t : chain::EvaluationTables(log, e)) PrintTable(t);
  if (!e.budget) std::printf("\n%s\n", chain::kNoBudgetReason);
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
  std::fflush(stdout);
  ProvenanceRequest req;
  req.tool = "eval-chain";
  req.operator_name = o.operator_name;
  req.inputs = inputs;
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

int Evaluate(const Options& o) {
  const chain::ChainProtocol protocol = ProtocolOption(o);
  std::optional<rigs::RenderDisplay> display;
  CheckOutputs(o, display);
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
  std::optional<rigs::RenderDisplay> display;
  CheckOutputs(o, display);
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
  AbortOnInterrupt(control);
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
    throw RunNotCompleted("the " + o.protocol + " run " + rigs::ToString(result.run.status) + " at step " +
                          std::to_string(result.run.next_step) + ": " + result.run.message + "\n" + kept +
                          "; no evaluation was written");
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
  try {
    return run->parsed() ? Run(o) : Evaluate(o);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "eval-chain: %s\n", e.what());
    return 2;
  } catch (const RunNotCompleted& e) {
    std::fprintf(stderr, "eval-chain: %s\n", e.what());
    return 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval-chain: %s\n", e.what());
    return 1;
  }
}
