#include "apps/common/app.h"

#include <csignal>
#include <cstdio>
#include <set>

#include "apps/cal-intrinsics/outputs.h"

namespace calbench::app {
namespace {

// Set from the SIGINT handler: a lock-free flag and the pause flag of the
// bench run under way (both async-signal-safe to store).
volatile std::sig_atomic_t g_interrupted = 0;
std::atomic<std::atomic<bool>*> g_run_pause{nullptr};

extern "C" void OnInterrupt(int) {
  g_interrupted = 1;
  if (std::atomic<bool>* pause = g_run_pause.load()) pause->store(true);
}

void CatchInterrupt() {
  struct sigaction action {};
  action.sa_handler = OnInterrupt;
  action.sa_flags = SA_RESETHAND;  // a second Ctrl-C: the default, at once
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
}

}  // namespace

bool Interrupted() { return g_interrupted != 0; }

void StopIfInterrupted(const std::string& where) {
  if (Interrupted()) throw Interruption("interrupted (Ctrl-C) " + where);
}

PauseRunOnInterrupt::PauseRunOnInterrupt(std::atomic<bool>& pause_requested) {
  g_run_pause.store(&pause_requested);
  if (Interrupted()) pause_requested.store(true);
}

PauseRunOnInterrupt::~PauseRunOnInterrupt() { g_run_pause.store(nullptr); }

void Say(const std::string& text) {
  if (std::printf("%s\n", text.c_str()) < 0 || std::fflush(stdout) != 0) {
    std::clearerr(stdout);
    throw OutputClosed("standard output was closed (the program reading it exited) while the work went on; "
                       "run again with the output into a file (> log.txt) or a pager");
  }
}

std::filesystem::path FixtureFile(const std::string& arg, const std::filesystem::path& fixtures_root,
                                  const std::string& folder, const std::string& what) {
  namespace fs = std::filesystem;
  if (fs::is_regular_file(arg)) return arg;
  const fs::path file = fixtures_root / folder / (arg + ".json");
  if (fs::is_regular_file(file)) return file;
  std::set<std::string> ids;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(fixtures_root / folder, ec))
    if (e.path().extension() == ".json") ids.insert(e.path().stem().string());
  std::string list;
  for (const std::string& id : ids) list += (list.empty() ? "" : ", ") + id;
  throw FixtureNotFound(what + " " + arg + ": neither a file nor a fixtures/" + folder + " id (no " + file.string() +
                        "; ids: " + (list.empty() ? "none found" : list) + ")");
}

std::string Num(double v, int digits) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

void CheckOutputFile(const std::string& option, const std::string& path, bool force) {
  try {
    CheckOutputPaths({{option, path}}, force);
  } catch (const OutputPathError& e) {
    throw UsageError(e.what());
  }
}

std::optional<rigs::RenderDisplay> PrepareReportFolder(const std::string& folder, bool force,
                                                       const std::string& option) {
  if (folder.empty()) return std::nullopt;
  try {
    report::CheckReportFolder(folder, force);
  } catch (const report::ReportFolderError& e) {
    throw UsageError(option + " " + e.what());
  }
  return std::optional<rigs::RenderDisplay>(std::in_place);
}

bool WriteReport(const char* tool, const std::function<report::ReportWritten()>& write, const std::string& written) {
  try {
    const report::ReportWritten w = write();
    Say("report page: " + (w.dir / "index.html").string());
    if (w.backup) Say("(the previous report folder is kept as " + w.backup->string() + ")");
    return true;
  } catch (const OutputClosed&) {
    throw;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: cannot write the report folder: %s\n(%s)\n", tool, e.what(), written.c_str());
    return false;
  }
}

int RunReportingErrors(const char* tool, const std::function<int()>& run) {
  std::signal(SIGPIPE, SIG_IGN);
  CatchInterrupt();
  try {
    return run();
  } catch (const UsageError& e) {
    std::fprintf(stderr, "%s: %s\n", tool, e.what());
    return 2;
  } catch (const Interruption& e) {
    std::fprintf(stderr, "%s: %s\n", tool, e.what());
    return 130;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\nnothing written\n", tool, e.what());
    return 1;
  }
}

}  // namespace calbench::app
