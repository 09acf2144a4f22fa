// cal-axis-test: ISO 230-2 positioning accuracy and repeatability test of one
// axis of a bench, against its reference measurement (interferometer).
//
//   cal-axis-test --bench BENCH --axis NAME --runlog RUN.jsonl -o REPORT.json
//                 [--targets 11] [--cycles 5] [--overrun 2] [--force] [--dry-run]
//   cal-axis-test --bench BENCH --resume RUN.jsonl -o REPORT.json [--force]
//   cal-axis-test --from-runlog RUN.jsonl -o REPORT.json [--force]
//   cal-axis-test --evaluate MEASURED.csv|.json -o REPORT.json [--axis NAME] [--force]
//
// BENCH is a bench file or a bench id (fixtures/benches/<id>.json). The
// report is a calibration document of kind "axis-test" (figures in mm). It
// is computed from the run log alone, so --from-runlog (formerly --report,
// still accepted) writes it again from any completed log, and --resume of a
// completed log writes its report. --evaluate computes it from deviations
// measured elsewhere: a laser interferometer's export as CSV or JSON
// (libcal/accuracy/measurement_file.h describes what is accepted). The
// run log fixes the protocol: with --resume, --axis, --targets, --cycles and
// --overrun may only repeat the log's values; a different value is refused.
// The report path is checked before the run starts; an existing report is
// replaced only with --force (the old one is kept as REPORT.bak-<UTC time>),
// and it is written atomically: complete or not at all. One process at a
// time writes a run log (it is locked). Any form takes --report-dir DIR: a
// report folder with the ISO 230-2 deviation plot and the figures (it is
// not "--report DIR", the name other tools use, because --report RUNLOG
// came first here); DIR and a display to draw on are checked before the run.
//
// Ctrl-C during the run once: pause at the next checkpoint (then resume or
// abort); twice: abort. A killed run continues with --resume RUN.jsonl.
// Ctrl-C before the run or before the report is written stops there (exit
// 130), and a closed stdout stops the work, nothing written (exit 1), as
// every calbench tool (apps/common/app.h).
//
// Exit status: 0 report written (or --dry-run without problems); 1 error
// (bench, run log, measurement file, device, report file or folder); 2
// usage error, or problems found by --dry-run; 3 aborted; 4 failed; 130
// Ctrl-C outside the run.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <atomic>
#include <cctype>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <initializer_list>
#include <iostream>
#include <optional>
#include <string>

#include "apps/cal-axis-test/document.h"
#include "apps/common/app.h"
#include "apps/cal-axis-test/report_page.h"
#include "rigs/display/render_display.h"
#include "libcal/accuracy/measurement_file.h"
#include "libcal/io/atomic_file.h"
#include "libcal/io/document_error.h"
#include "libcal/io/provenance.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/iso230_protocol.h"
#include "rigs/protocol/runner.h"

namespace {

using namespace calbench;
using namespace calbench::rigs;
using app::Say;
using app::UsageError;
namespace fs = std::filesystem;

// The only global state: the signal handler's view of the run control and
// of the axis under test (the library takes both by reference).
RunControl* g_control = nullptr;
Axis* g_axis = nullptr;

// First Ctrl-C: pause at the next checkpoint. Second: abort, ending the move
// in progress now (Axis::stop() only stores an atomic flag, which is
// async-signal-safe); the interrupted move is replayed on --resume.
extern "C" void OnSigint(int) {
  if (!g_control) return;
  if (!g_control->pause_requested.exchange(true)) return;
  g_control->abort_requested = true;
  if (g_axis) g_axis->stop();
}

void InstallSigint(RunControl& control, Axis& axis) {
  g_control = &control;
  g_axis = &axis;
  struct sigaction sa {};
  sa.sa_handler = OnSigint;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: Ctrl-C interrupts an operator prompt
  sigaction(SIGINT, &sa, nullptr);
}

// Asks until the answer is one of `words` or its first letter (any case);
// an empty line or a typo asks again. Returns the word's first letter, or 0
// when stdin ends or Ctrl-C interrupts the prompt.
char AskOperator(const std::string& question, std::initializer_list<std::string> words) {
  for (;;) {
    std::cout << question << std::flush;
    std::string answer;
    if (!std::getline(std::cin, answer)) return 0;
    std::string a;
    for (char c : answer)
      if (!std::isspace((unsigned char)c)) a += char(std::tolower((unsigned char)c));
    for (const std::string& w : words)
      if (a == w || a == w.substr(0, 1)) return w[0];
    std::string list;
    for (const std::string& w : words) list += (list.empty() ? "" : " or ") + w;
    std::cout << "please answer " << list << "\n";
  }
}

struct Options {
  std::string bench, axis, runlog, resume, from_runlog, evaluate, report, report_dir, operator_name;
  std::vector<std::string> command_line;
  int targets = 11, cycles = 5;
  double overrun = 2;
  bool dry_run = false, force = false;
};

void PrintFigures(const calbench::accuracy::AxisFigures& f) {
  const double um = 1000;
  Say("ISO 230-2 figures (um):");
  Say(fmt::format("  A  = {:8.2f}   (A up {:.2f}, A down {:.2f})", um * f.accuracy, um * f.accuracy_up,
                  um * f.accuracy_down));
  Say(fmt::format("  R  = {:8.2f}   (R up {:.2f}, R down {:.2f})", um * f.repeatability, um * f.repeatability_up,
                  um * f.repeatability_down));
  Say(fmt::format("  B  = {:8.2f}   (mean B {:.2f})", um * f.reversal, um * f.mean_reversal));
  Say(fmt::format("  E  = {:8.2f}   (E up {:.2f}, E down {:.2f})", um * f.systematic, um * f.systematic_up,
                  um * f.systematic_down));
  Say(fmt::format("  M  = {:8.2f}", um * f.mean_bidirectional));
}

// With --resume the run log fixes the protocol: an option may repeat the
// log's value, never change it.
void CheckResumeOptions(const CLI::App& app, const Options& o, const Iso230Params& logged) {
  const auto refuse = [&](const std::string& option, const std::string& given,
                          const std::string& in_log) {
    throw UsageError(option + " " + given + " differs from the run log's " + in_log + ": " +
                     o.resume + " fixes the protocol (drop " + option + " to resume)");
  };
  if (app.count("--axis") && o.axis != logged.axis) refuse("--axis", o.axis, logged.axis);
  if (app.count("--targets") && o.targets != logged.targets)
    refuse("--targets", std::to_string(o.targets), std::to_string(logged.targets));
  if (app.count("--cycles") && o.cycles != logged.cycles)
    refuse("--cycles", std::to_string(o.cycles), std::to_string(logged.cycles));
  if (app.count("--overrun") && o.overrun != logged.overrun)
    refuse("--overrun", fmt::format("{}", o.overrun), fmt::format("{}", logged.overrun));
  if (app.count("--runlog") && fs::path(o.runlog) != fs::path(o.resume))
    throw UsageError("--runlog " + o.runlog + " with --resume " + o.resume +
                     ": give the run log once, as --resume");
}

Iso230Params MakeParams(const CLI::App& app, const Options& o, const Bench& bench) {
  if (!o.resume.empty()) {
    const Iso230Params logged = Iso230ParamsFromRunLog(o.resume);
    CheckResumeOptions(app, o, logged);
    return logged;
  }
  try {
    bench.devices.axis(o.axis);
  } catch (const DeviceError& e) {
    throw UsageError("--axis " + std::string(e.what()));
  }
  Iso230Params p;
  p.axis = o.axis;
  p.reference = bench.reference_for(o.axis);
  p.targets = o.targets;
  p.cycles = o.cycles;
  p.overrun = o.overrun;
  return p;
}

Protocol MakeProtocol(const Iso230Params& params, const Bench& bench) {
  try {
    return MakeIso230Protocol(params, bench.devices.axis(params.axis));
  } catch (const std::invalid_argument& e) {  // options that leave no protocol (--overrun)
    throw UsageError(e.what());
  }
}

int DryRun(const Protocol& p, const Bench& bench) {
  const std::string listing = ListProtocol(p);
  Say(listing.ends_with('\n') ? listing.substr(0, listing.size() - 1) : listing);
  const auto problems = CheckProtocol(p, bench.devices);
  for (const std::string& s : problems) std::cerr << "problem: " << s << "\n";
  Say(fmt::format("estimated duration: {:.1f} s", EstimateDuration(p, bench.devices)));
  return problems.empty() ? 0 : 2;
}

struct Report {
  CalibrationDocument document;
  accuracy::AxisFigures figures;
  std::string rewrite_hint;  // how to write it again if writing fails
};

// The report of a run, from its run log alone (so that a resumed run and
// --from-runlog give the uninterrupted run's report).
Report ReportOfRunLog(const Options& o, const fs::path& log) {
  const RunLogContents contents = ReadRunLog(log);
  if (!RunCompleted(contents))
    throw RunLogError("run log " + log.string() + ": the run has not completed; continue it with "
                      "--resume " + log.string());
  const nlohmann::json start = ReadStartRecord(log);
  const Iso230Params params = Iso230ParamsFromRunLog(log);
  AxisTest test{params.axis, Iso230RunLogDeviations(log, params),
                {{"by", "bench run"},
                 {"runlog", log.string()},
                 {"bench_file", start.at("bench_file")},
                 {"bench_sha256", start.at("bench_sha256")},
                 {"started_utc", start.at("time_utc")},
                 {"tool_version_of_run", start.at("tool_version")},
                 {"parameters", ToJson(params)}}};
  ProvenanceRequest req;
  req.tool = "cal-axis-test";
  req.operator_name = start.at("operator").get<std::string>();
  req.inputs = {log};
  // The bench (its id) and the calibrations of the devices used.
  req.fixture_ids.push_back(fs::path(start.at("bench_file").get<std::string>()).stem().string());
  for (const auto& [device, calibration] : start.at("calibrations").items())
    if (!calibration.get<std::string>().empty())  // a device without a calibration has ""
      req.fixture_ids.push_back(calibration.get<std::string>());
  req.command_line = o.command_line;
  // A bench run may be shorter than the standard's test (--cycles 2 to
  // try a set-up): its report says so rather than passing for one.
  const std::string shortfall =
      accuracy::Iso230Shortfall(params.cycles, params.targets,
                                test.deviations.back().target - test.deviations.front().target);
  test.measurement["meets_iso230_2_minimum"] = shortfall.empty();
  if (!shortfall.empty()) {
    test.measurement["iso230_2_shortfall"] = shortfall;
    Say("note: not a complete ISO 230-2 test: " + shortfall);
  }
  const accuracy::AxisFigures figures = accuracy::EvaluateIso230(test.deviations);
  return {MakeAxisTestDocument(test, figures, MakeProvenance(req)), figures,
          "the run log " + log.string() + " is complete: write the report with --from-runlog " +
              log.string() + " -o REPORT"};
}

// The report of deviations measured elsewhere (an interferometer export).
Report ReportOfMeasurements(const Options& o) {
  const accuracy::Iso230Measurements m = accuracy::ReadIso230Measurements(o.evaluate);
  if (!o.axis.empty() && !m.axis.empty() && o.axis != m.axis)
    throw UsageError("--axis " + o.axis + " differs from the axis " + m.axis + " that " + o.evaluate +
                     " names: drop --axis or correct the file");
  AxisTest test{o.axis.empty() ? m.axis : o.axis, m.data,
                {{"by", "interferometer export"},
                 {"file", o.evaluate},
                 {"position_unit", m.position_unit},
                 {"deviation_unit", m.deviation_unit},
                 {"run_labels", m.runs},
                 {"meets_iso230_2_minimum", true}}};  // the reader refuses less
  ProvenanceRequest req;
  req.tool = "cal-axis-test";
  req.operator_name = o.operator_name;
  req.inputs = {o.evaluate};
  req.command_line = o.command_line;
  Say(o.evaluate + ": " + std::to_string(m.data.size()) + " targets x " + std::to_string(m.runs.size()) +
      " runs, both directions (positions in " + m.position_unit + ", deviations in " + m.deviation_unit + ")");
  const accuracy::AxisFigures figures = accuracy::EvaluateIso230(test.deviations);
  return {MakeAxisTestDocument(test, figures, MakeProvenance(req)), figures,
          "evaluate " + o.evaluate + " again"};
}

int WriteOutputs(const Options& o, const Report& result) {
  PrintFigures(result.figures);
  app::StopIfInterrupted("before the report was written: no report written; " + result.rewrite_hint);
  try {
    const calbench::WriteResult r = calbench::WriteDocument(o.report, result.document, {.force = o.force});
    Say("report: " + r.path.string());
    if (r.backup) Say("(the previous report is kept as " + r.backup->string() + ")");
  } catch (const calbench::FileWriteError& e) {
    std::fprintf(stderr, "cal-axis-test: cannot write the report: %s\nno report written; %s\n",
                 e.what(), result.rewrite_hint.c_str());
    return 1;
  }
  if (o.report_dir.empty()) return 0;
  const bool written = app::WriteReport(
      "cal-axis-test", [&] { return WriteAxisTestReport(o.report_dir, result.document, result.figures, o.force); },
      "the report " + o.report + " is written");
  return written ? 0 : 1;
}

int Run(const CLI::App& app, const Options& o) {
  // Refused before anything runs, a report that could not be written (a
  // 20-minute test must not end in a failure to write its output), and the
  // report folder with a display to draw its figure on.
  if (!o.dry_run) app::CheckOutputFile("-o", o.report, o.force);
  const std::optional<RenderDisplay> display =
      o.dry_run ? std::nullopt : app::PrepareReportFolder(o.report_dir, o.force, "--report-dir");
  if (!o.from_runlog.empty()) return WriteOutputs(o, ReportOfRunLog(o, o.from_runlog));
  if (!o.evaluate.empty()) return WriteOutputs(o, ReportOfMeasurements(o));

  const fs::path bench_file = ResolveBenchFile(o.bench, CALBENCH_FIXTURES_DIR);
  Bench bench = LoadBench(bench_file);
  const Iso230Params params = MakeParams(app, o, bench);
  const Protocol protocol = MakeProtocol(params, bench);
  if (o.dry_run) return DryRun(protocol, bench);

  app::StopIfInterrupted("before the run started: nothing moved, nothing written");
  RunControl control;
  InstallSigint(control, bench.devices.axis(params.axis));  // from here Ctrl-C pauses the run
  control.on_pause = [] { return AskOperator("paused. [r]esume or [a]bort? ", {"resume", "abort"}) == 'r'; };
  control.on_prompt = [](const std::string& text) { return AskOperator(text + " [y/n] ", {"yes", "no"}) == 'y'; };
  const RunInfo info{std::string(CALBENCH_VERSION) + "+" + CALBENCH_GIT_HASH, o.operator_name,
                     bench_file, bench.sha256};
  const std::string log = o.resume.empty() ? o.runlog : o.resume;
  Say(fmt::format("running {} on {} ({} steps, about {:.0f} s)", protocol.name, params.axis, protocol.steps.size(),
                  EstimateDuration(protocol, bench.devices)));
  const RunResult r = o.resume.empty() ? StartRun(protocol, bench.devices, info, log, control)
                                       : ResumeRun(protocol, bench.devices, info, log, control);
  if (r.status != RunStatus::completed) {
    std::fprintf(stderr, "run %s at step %zu: %s\n(continue with --resume %s)\n",
                 ToString(r.status), r.next_step, r.message.c_str(), log.c_str());
    return r.status == RunStatus::aborted ? 3 : 4;
  }
  if (!r.message.empty()) Say(log + ": " + r.message);
  return WriteOutputs(o, ReportOfRunLog(o, log));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ISO 230-2 positioning test of one bench axis"};
  Options o;
  o.command_line = calbench::CommandLine(argc, argv);
  auto* bench = app.add_option("--bench", o.bench, "bench file or id (fixtures/benches/<id>.json)");
  auto* axis = app.add_option("--axis", o.axis, "axis to test (bench device name)");
  auto* targets = app.add_option("--targets", o.targets, "number of target positions")
                      ->check(CLI::Range(2, 1000));
  auto* cycles = app.add_option("--cycles", o.cycles, "bidirectional cycles")->check(CLI::Range(2, 100));
  auto* overrun = app.add_option("--overrun", o.overrun,
                                 "overrun beyond the end targets (axis units), > 0 and under a "
                                 "quarter of the soft range");
  auto* dry_run = app.add_flag("--dry-run", o.dry_run, "list, check and time the protocol; move nothing");
  auto* resume = app.add_option("--resume", o.resume,
                                "continue the run recorded in this run log (it fixes the protocol)");
  auto* runlog = app.add_option("--runlog", o.runlog, "run log to create (JSON Lines)");
  auto* from_runlog =
      app.add_option("--from-runlog,--report", o.from_runlog,
                     "write the report of this completed run log; run nothing (--report is the "
                     "old spelling)")
          ->excludes(bench, axis, targets, cycles, overrun, dry_run, resume, runlog);
  app.add_option("--evaluate", o.evaluate,
                 "evaluate deviations measured elsewhere: an interferometer export, CSV or JSON; "
                 "run nothing")
      ->excludes(bench, targets, cycles, overrun, dry_run, resume, runlog, from_runlog);
  app.add_option("-o,--output", o.report, "report file (calibration document, kind axis-test; mm)");
  app.add_option("--report-dir", o.report_dir,
                 "also write a report folder: an HTML page with the ISO 230-2 deviation plot and "
                 "the figures (absent or empty; replaced only with --force)");
  app.add_flag("--force", o.force, "replace an existing report (the old one is kept as .bak-<UTC time>)");
  if (const char* user = std::getenv("USER")) o.operator_name = user;
  app.add_option("--operator", o.operator_name,
                 "operator name for the run log, or for the provenance of --evaluate (default $USER)");
  try {
    app.parse(argc, argv);
    const bool run_nothing = !o.from_runlog.empty() || !o.evaluate.empty();
    if (!run_nothing && o.bench.empty()) throw CLI::RequiredError("--bench");
    if (!run_nothing && o.resume.empty() && o.axis.empty()) throw CLI::RequiredError("--axis");
    if (!o.dry_run && !run_nothing && o.resume.empty() && o.runlog.empty())
      throw CLI::RequiredError("--runlog");
    if (!o.dry_run && o.report.empty()) throw CLI::RequiredError("-o");
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help is not an error
  }
  return app::RunReportingErrors("cal-axis-test", [&] { return Run(app, o); });
}
