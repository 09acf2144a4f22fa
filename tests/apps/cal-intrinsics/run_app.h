// Runs a tool's binary as a process, as an engineer would, and captures
// what it printed: shared by the apps' process-level tests (RunApp is
// cal-intrinsics; RunProgram any built binary).
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace calbench::apptest {

inline const std::string kCalIntrinsicsApp =
    CALBENCH_BINARY_DIR "/apps/cal-intrinsics/cal-intrinsics";

struct AppResult {
  int status = -1;
  std::string output;  // stdout + stderr
};

// An empty folder under the build tree for one test: suite/name.
inline std::filesystem::path FreshDir(const std::string& suite, const std::string& name) {
  const std::filesystem::path d = std::filesystem::path(CALBENCH_BINARY_DIR) / suite / name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

// A file's whole content ("" if it cannot be read).
inline std::string Slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs binary with args (a shell command line's rest); its output goes
// through dir/log.txt.
inline AppResult RunProgram(const std::string& binary, const std::string& args, const std::filesystem::path& dir) {
  const std::filesystem::path log = dir / "log.txt";
  const std::string cmd = binary + " " + args + " > " + log.string() + " 2>&1";
  const int raw = std::system(cmd.c_str());
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, Slurp(log)};
}

// Runs binary with args (a shell command line's rest), reading its stdout
// and stderr through a pipe (no file).
inline AppResult RunPiped(const std::string& binary, const std::string& args) {
  const std::string cmd = binary + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return {};
  AppResult r;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, pipe)) r.output += buf;
  const int raw = pclose(pipe);
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  return r;
}

// Runs cal-intrinsics with args; its output goes through dir/log.txt.
inline AppResult RunApp(const std::string& args, const std::filesystem::path& dir) {
  return RunProgram(kCalIntrinsicsApp, args, dir);
}

}  // namespace calbench::apptest
