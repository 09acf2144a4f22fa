// cal-axis-test: ISO 230-2 positioning accuracy and repeatability test of one
// axis of a bench, against its reference measurement (interferometer).
//
//   cal-axis-test --bench FILE --axis NAME --runlog RUN.jsonl -o REPORT.json
//                 [--targets N] [--cycles 5] [--dry-run] [--resume RUN.jsonl]
//
// Ctrl-C once: pause at the next checkpoint (then resume or abort); twice:
// abort. A killed run continues with --resume RUN.jsonl.
#include <CLI/CLI.hpp>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>

#include "libcal/io/sha256.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/iso230_protocol.h"
#include "rigs/protocol/runner.h"

namespace {

using namespace calbench::rigs;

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

bool AskOperator(const std::string& question) {
  std::cout << question << std::flush;
  std::string answer;
  if (!std::getline(std::cin, answer)) return false;
  return !answer.empty() && (answer[0] == 'y' || answer[0] == 'r');
}

struct Options {
  std::string bench, axis, runlog, resume, report, operator_name;
  int targets = 11, cycles = 5;
  double overrun = 2;
  bool dry_run = false;
};

void PrintFigures(const calbench::accuracy::AxisFigures& f) {
  const double um = 1000;
  std::printf("ISO 230-2 figures (um):\n");
  std::printf("  A  = %8.2f   (A up %.2f, A down %.2f)\n", um * f.accuracy, um * f.accuracy_up,
              um * f.accuracy_down);
  std::printf("  R  = %8.2f   (R up %.2f, R down %.2f)\n", um * f.repeatability,
              um * f.repeatability_up, um * f.repeatability_down);
  std::printf("  B  = %8.2f   (mean B %.2f)\n", um * f.reversal, um * f.mean_reversal);
  std::printf("  E  = %8.2f   (E up %.2f, E down %.2f)\n", um * f.systematic, um * f.systematic_up,
              um * f.systematic_down);
  std::printf("  M  = %8.2f\n", um * f.mean_bidirectional);
}

Iso230Params MakeParams(const Options& o, const Bench& bench) {
  if (!o.resume.empty())  // the run log fixes the protocol; flags cannot change it
    return Iso230ParamsFromJson(ReadStartRecord(o.resume).at("protocol").at("parameters"));
  Iso230Params p;
  p.axis = o.axis;
  p.reference = bench.reference_for(o.axis);
  p.targets = o.targets;
  p.cycles = o.cycles;
  p.overrun = o.overrun;
  return p;
}

int DryRun(const Protocol& p, const Bench& bench) {
  std::cout << ListProtocol(p);
  const auto problems = CheckProtocol(p, bench.devices);
  for (const std::string& s : problems) std::cerr << "problem: " << s << "\n";
  std::printf("estimated duration: %.1f s\n", EstimateDuration(p, bench.devices));
  return problems.empty() ? 0 : 2;
}

int Run(const Options& o) {
  Bench bench = LoadBench(o.bench);
  const Iso230Params params = MakeParams(o, bench);
  const Protocol protocol = MakeIso230Protocol(params, bench.devices.axis(params.axis));
  if (o.dry_run) return DryRun(protocol, bench);

  RunControl control;
  InstallSigint(control, bench.devices.axis(params.axis));
  control.on_pause = [] { return AskOperator("paused. [r]esume or [a]bort? "); };
  control.on_prompt = [](const std::string& text) { return AskOperator(text + " [y/n] "); };
  const RunInfo info{std::string(CALBENCH_VERSION) + "+" + CALBENCH_GIT_HASH, o.operator_name,
                     o.bench, bench.sha256};
  const std::string log = o.resume.empty() ? o.runlog : o.resume;
  std::printf("running %s on %s (%zu steps, about %.0f s)\n", protocol.name.c_str(),
              params.axis.c_str(), protocol.steps.size(), EstimateDuration(protocol, bench.devices));
  const RunResult r = o.resume.empty() ? StartRun(protocol, bench.devices, info, log, control)
                                       : ResumeRun(protocol, bench.devices, info, log, control);
  if (r.status != RunStatus::completed) {
    std::fprintf(stderr, "run %s at step %zu: %s\n(continue with --resume %s)\n",
                 ToString(r.status), r.next_step, r.message.c_str(), log.c_str());
    return r.status == RunStatus::aborted ? 3 : 4;
  }
  const auto figures = EvaluateIso230Samples(ReadSamples(log), params);
  PrintFigures(figures);
  nlohmann::json report = {{"test", "ISO 230-2:2014"}, {"units", "um"},
                           {"bench_file", o.bench},   {"bench_sha256", bench.sha256},
                           {"runlog", log},           {"parameters", ToJson(params)},
                           {"figures", FiguresToJson(figures, 1000)}};
  std::ofstream(o.report) << report.dump(2) << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ISO 230-2 positioning test of one bench axis"};
  Options o;
  app.add_option("--bench", o.bench, "bench file (fixtures/benches/*.json)")->required();
  app.add_option("--axis", o.axis, "axis to test (bench device name)");
  app.add_option("--targets", o.targets, "number of target positions")->check(CLI::Range(2, 1000));
  app.add_option("--cycles", o.cycles, "bidirectional cycles")->check(CLI::Range(2, 100));
  app.add_option("--overrun", o.overrun, "overrun beyond the end targets (axis units)");
  app.add_flag("--dry-run", o.dry_run, "list, check and time the protocol; move nothing");
  app.add_option("--resume", o.resume, "continue the run recorded in this run log");
  app.add_option("--runlog", o.runlog, "run log to create (JSON Lines)");
  app.add_option("-o,--output", o.report, "report file (JSON, figures in um)");
  if (const char* user = std::getenv("USER")) o.operator_name = user;
  app.add_option("--operator", o.operator_name, "operator name for the run log (default $USER)");
  CLI11_PARSE(app, argc, argv);
  try {
    if (o.resume.empty() && o.axis.empty()) throw CLI::RequiredError("--axis");
    if (!o.dry_run && o.resume.empty() && o.runlog.empty()) throw CLI::RequiredError("--runlog");
    if (!o.dry_run && o.report.empty()) throw CLI::RequiredError("-o");
  } catch (const CLI::Error& e) {
    return app.exit(e);
  }
  try {
    return Run(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cal-axis-test: %s\n", e.what());
    return 1;
  }
}
