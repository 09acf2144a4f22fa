// Running the calbench command-line tools from the session, exactly as a
// bench engineer would at the prompt, with their output kept in a log.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace calbench::session {

// Path of a sibling tool: next to this executable (installed bin/) or in
// the build tree's apps/<name>/<name>. Throws if it cannot be found.
std::filesystem::path ToolPath(const std::string& name);

struct ToolRun {
  int exit_code = -1;
  std::filesystem::path log;  // stdout + stderr of the run
  std::string command;
};

// Runs the tool with arguments, its output going to log. Never throws for
// a non-zero exit: the caller reports it.
ToolRun RunTool(const std::string& name, const std::vector<std::string>& args,
                const std::filesystem::path& log);

}  // namespace calbench::session
