// Helpers shared by the protocol tests: the default simulated bench (with
// edits) and temporary files.
#pragma once

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "rigs/protocol/bench.h"
#include "rigs/protocol/runner.h"

namespace calbench::rigs::testing {

// A shipped bench file of fixtures/benches by its id ("marker-sim", ...).
inline nlohmann::json ShippedBenchJson(const std::string& id) {
  std::ifstream in(std::string(CALBENCH_FIXTURES_DIR) + "/benches/" + id + ".json");
  return nlohmann::json::parse(in);
}

inline nlohmann::json DefaultBenchJson() { return ShippedBenchJson("sim-default"); }

// A fresh directory per test, removed afterwards.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("calbench-" + std::string(info->test_suite_name()) + "-" + info->name() + "-" +
             std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

inline std::filesystem::path WriteJson(const std::filesystem::path& p, const nlohmann::json& j) {
  std::ofstream(p) << j.dump(2);
  return p;
}

// Runs `run` in a child process that SIGKILLs itself before protocol step k
// (a crash at any moment between steps); fails the test unless it died so.
inline void RunAndKillAt(const std::function<void(RunControl&)>& run, size_t k) {
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    RunControl control;
    control.before_step = [k](size_t step) {
      if (step == k) ::kill(::getpid(), SIGKILL);
    };
    try {
      run(control);
    } catch (...) {
      ::_exit(3);
    }
    ::_exit(0);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "child did not die at " << k;
}

// The ids of the shipped benches as an error message lists them: the
// fixtures/benches file stems, sorted, ", "-separated (read from the folder,
// so a new bench does not break the tests that check the listing).
inline std::string ShippedBenchIds() {
  std::vector<std::string> ids;
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(CALBENCH_FIXTURES_DIR) / "benches")) {
    if (e.path().extension() == ".json") ids.push_back(e.path().stem().string());
  }
  std::sort(ids.begin(), ids.end());
  std::string out;
  for (const std::string& id : ids) out += (out.empty() ? "" : ", ") + id;
  return out;
}

}  // namespace calbench::rigs::testing
