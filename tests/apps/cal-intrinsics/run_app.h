// Runs a tool's binary as a process, as an engineer would, and captures
// what it printed: shared by the apps' process-level tests (RunApp is
// cal-intrinsics; RunProgram any built binary).
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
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

// Runs binary with args with its stdout a pipe whose reader has gone (as
// in `binary args | head -1` once head has exited) and SIGPIPE at its
// default, as a shell starts it; stderr goes through dir/log.txt.
inline AppResult RunIntoClosedPipe(const std::string& binary, const std::string& args,
                                   const std::filesystem::path& dir) {
  int fds[2];
  if (::pipe(fds) != 0) return {};
  ::close(fds[0]);
  const std::filesystem::path log = dir / "log.txt";
  const std::string cmd = "exec " + binary + " " + args + " 2> " + log.string();
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(fds[1], 1);
    ::close(fds[1]);
    std::signal(SIGPIPE, SIG_DFL);
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(fds[1]);
  int raw = 0;
  if (pid < 0 || ::waitpid(pid, &raw, 0) != pid) return {};
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, Slurp(log)};
}

// Runs binary with args, reading its stdout through a pipe, and presses
// Ctrl-C (SIGINT) once a line containing `trigger` has been printed; output
// is stdout then stderr (through dir/log.txt). No trigger line: no signal.
inline AppResult RunAndInterrupt(const std::string& binary, const std::string& args, const std::filesystem::path& dir,
                                 const std::string& trigger) {
  int fds[2];
  if (::pipe(fds) != 0) return {};
  const std::filesystem::path log = dir / "log.txt";
  const std::string cmd = "exec " + binary + " " + args + " 2> " + log.string();
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    ::dup2(fds[1], 1);
    ::close(fds[1]);
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(fds[1]);
  AppResult r;
  FILE* out = ::fdopen(fds[0], "r");
  char buf[4096];
  bool sent = false;
  while (out && std::fgets(buf, sizeof buf, out)) {
    r.output += buf;
    if (!sent && r.output.find(trigger) != std::string::npos) sent = ::kill(pid, SIGINT) == 0;
  }
  if (out) std::fclose(out);
  int raw = 0;
  if (pid < 0 || ::waitpid(pid, &raw, 0) != pid) return {};
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.output += Slurp(log);
  return r;
}

// Runs cal-intrinsics with args; its output goes through dir/log.txt.
inline AppResult RunApp(const std::string& args, const std::filesystem::path& dir) {
  return RunProgram(kCalIntrinsicsApp, args, dir);
}

}  // namespace calbench::apptest
