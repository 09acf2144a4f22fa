#include "apps/calbench-session/tools.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <stdexcept>

namespace calbench::session {
namespace {

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace

std::filesystem::path ToolPath(const std::string& name) {
  const auto self = std::filesystem::read_symlink("/proc/self/exe");
  const auto dir = self.parent_path();
  for (const auto& candidate : {dir / name, dir.parent_path() / name / name}) {
    if (std::filesystem::exists(candidate)) return candidate;
  }
  throw std::runtime_error("cannot find the tool '" + name + "' next to " + self.string() +
                           " (build it: cmake --build --preset ci --target " + name + ")");
}

ToolRun RunTool(const std::string& name, const std::vector<std::string>& args,
                const std::filesystem::path& log) {
  ToolRun run;
  run.log = log;
  run.command = Quote(ToolPath(name).string());
  for (const auto& a : args) run.command += " " + Quote(a);
  const std::string shell = run.command + " > " + Quote(log.string()) + " 2>&1";
  const int status = std::system(shell.c_str());
  run.exit_code = (status != -1 && WIFEXITED(status)) ? WEXITSTATUS(status) : -1;
  return run;
}

}  // namespace calbench::session
