// What the command-line programs share (apps/*/main.cc), so that each stays
// thin and every one reports progress and errors the same way:
//
//   int main(int argc, char** argv) {
//     ... parse (CLI11; a parse error exits 2) ...
//     return app::RunReportingErrors("cal-wedge", [&] { return RunTool(o); });
//   }
//
// Progress goes to stdout one line at a time, flushed, so that it reaches a
// pipe at once. Standard output closed under the program (`tool ... | head
// -1`: the reader exited) is not a silent death by SIGPIPE: the next line
// throws OutputClosed and the program stops, saying so on stderr, exit 1,
// with nothing written (documents are written atomically at the end).
//
// Ctrl-C asks the work to stop at its next safe point: between volumes or
// frames (StopIfInterrupted), at a bench run's next checkpoint
// (PauseRunOnInterrupt: the run ends aborted, its log kept for --resume),
// and always before an output is written. The program then says where it
// stopped and what is kept, exit 130. A second Ctrl-C ends it at once.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>

#include "libcal/report/html_report.h"
#include "rigs/display/render_display.h"

namespace calbench::app {

// A usage error (exit 2): an output that cannot be written, a bad option.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Standard output can no longer be written (a closed pipe).
class OutputClosed : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The work stopped on Ctrl-C (exit 130); what() says where and what is kept.
class Interruption : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One line to stdout, flushed. Throws OutputClosed when stdout is closed.
void Say(const std::string& text);

// A fixture option's value (--shape, --probe, --phantom, ...) that names
// neither a file nor a fixture id.
class FixtureNotFound : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The file of a fixture option: `arg` itself when it is a file, else the id's
// <fixtures_root>/<folder>/<arg>.json. Neither: FixtureNotFound naming
// `what` (the option), the value, the file looked for and the ids there are.
std::filesystem::path FixtureFile(const std::string& arg, const std::filesystem::path& fixtures_root,
                                  const std::string& folder, const std::string& what);

// v with `digits` decimals, for messages.
std::string Num(double v, int digits = 3);

// An output file named by `option` (e.g. "-o"), checked before the work
// with CheckOutputPaths (apps/cal-intrinsics/outputs.h): a UsageError
// naming the option and path when its folder is missing or not writable,
// when it is a directory, or when it exists and force is off.
void CheckOutputFile(const std::string& option, const std::string& path, bool force);

// The report folder checked before the work (UsageError naming `option`,
// --report or --report-dir: not empty without force, not creatable), and a
// display to draw the figures on; nullopt when no folder is given.
std::optional<rigs::RenderDisplay> PrepareReportFolder(const std::string& folder, bool force,
                                                       const std::string& option = "--report");

// Whether Ctrl-C was pressed (RunReportingErrors installs the handler).
bool Interrupted();
// Throws Interruption ("interrupted (Ctrl-C) <where>") once Ctrl-C was
// pressed: called between the steps of long work and before any output is
// written.
void StopIfInterrupted(const std::string& where);

// While alive, Ctrl-C also sets `pause_requested` (a bench run's
// RunControl::pause_requested: the runner pauses at its next checkpoint and,
// without an on_pause, ends the run aborted).
class PauseRunOnInterrupt {
 public:
  explicit PauseRunOnInterrupt(std::atomic<bool>& pause_requested);
  ~PauseRunOnInterrupt();
  PauseRunOnInterrupt(const PauseRunOnInterrupt&) = delete;
  PauseRunOnInterrupt& operator=(const PauseRunOnInterrupt&) = delete;
};

// Writes the report folder with write() and says where its page is (and
// where the folder it replaced is kept, with --force). When
// that fails: false, after printing "<tool>: cannot write the report
// folder: <why>" and "(<written>)" (what is written all the same) on stderr;
// the caller exits 3.
bool WriteReport(const char* tool, const std::function<report::ReportWritten()>& write, const std::string& written);

// The end of main(): ignores SIGPIPE (a closed stdout becomes OutputClosed),
// catches Ctrl-C (above), then run(). A UsageError is printed as "<tool>:
// <what>" (exit 2), an Interruption as "<tool>: <what>" (exit 130), any
// other exception as "<tool>: <what>" and "nothing written" (exit 1).
int RunReportingErrors(const char* tool, const std::function<int()>& run);

}  // namespace calbench::app
