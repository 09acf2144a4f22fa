// Runs the cal-intrinsics binary as a process, as an engineer would, and
// captures what it printed: shared by the app's process-level tests.
#pragma once

#include <sys/wait.h>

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

// Runs cal-intrinsics with args; its output goes through dir/log.txt.
inline AppResult RunApp(const std::string& args, const std::filesystem::path& dir) {
  const std::filesystem::path log = dir / "log.txt";
  const std::string cmd = kCalIntrinsicsApp + " " + args + " > " + log.string() + " 2>&1";
  const int raw = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream s;
  s << in.rdbuf();
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, s.str()};
}

}  // namespace calbench::apptest
