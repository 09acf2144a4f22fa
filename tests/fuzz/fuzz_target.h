// Helpers for the fuzz targets in this folder. Each target is a
// libFuzzer-style entry point, LLVMFuzzerTestOneInput, run by
// fuzz_driver.cc (or by libFuzzer itself): it feeds one input to one parser
// and aborts on anything but the parser's documented error, so that the
// driver saves the input.
#pragma once

#include <stdlib.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "libcal/io/document_error.h"

#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace calbench::fuzz {

inline std::string_view AsText(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// A finding: the parser broke its contract. Aborts, so the driver (or
// libFuzzer) saves the input.
[[noreturn]] inline void Finding(const std::string& what) {
  std::fprintf(stderr, "fuzz target finding: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

// Whose contract a target checks. For calbench's own file formats in
// libcal/io (kStrict) any exception but the documented one is a finding.
// For the parsers of other modules (kCrashesOnly) another std::exception is
// reported only with CALBENCH_FUZZ_STRICT=1 in the environment: in CI those
// targets look for crashes, hangs and sanitizer reports, and their owners
// turn the strict check on when their error types are tidy.
enum class Contract { kStrict, kCrashesOnly };

// Runs parse; the parser's documented error Expected is fine and is passed
// to check (which calls Finding if it is not good enough, e.g. does not name
// the input); any other exception is a finding (see Contract).
template <typename Expected, typename Parse, typename Check>
void ExpectOnly(Parse&& parse, Check&& check, Contract contract = Contract::kStrict) {
  try {
    parse();
  } catch (const Expected& e) {
    check(e);
  } catch (const std::exception& e) {
    static const bool strict_env = std::getenv("CALBENCH_FUZZ_STRICT") != nullptr;
    if (contract == Contract::kStrict || strict_env) {
      Finding(std::string("unexpected exception (not the documented error type): ") + e.what());
    }
  } catch (...) {
    Finding("unexpected exception of unknown type");
  }
}

// "<id>.json" for a fixture whose "id" could be a file name (so that
// mutations get past the loader's id == file name check to the numbers),
// else a name the id check refuses.
inline std::string FixtureFileName(const nlohmann::json& json) {
  if (json.is_object() && json.contains("id") && json["id"].is_string()) {
    const std::string id = json["id"].get<std::string>();
    if (!id.empty() && id.size() < 200 && id.find('/') == std::string::npos && id[0] != '.') {
      return id + ".json";
    }
  }
  return "fuzz-fixture.json";
}

// For libcal/io's fixture loaders: parses the input (named after its own
// "id", see FixtureFileName) and hands the JSON and that name to
// load_and_check, which loads it and calls Finding on an accepted fixture
// that is not usable. The only error allowed is a DocumentError naming the
// input.
template <typename LoadAndCheck>
void FuzzFixture(const std::uint8_t* data, std::size_t size, LoadAndCheck&& load_and_check) {
  std::string file = "fuzz-fixture.json";
  ExpectOnly<DocumentError>(
      [&] {
        const nlohmann::json json = ParseJsonText(AsText(data, size), file);
        file = FixtureFileName(json);
        load_and_check(json, file);
      },
      [&](const DocumentError& e) {
        if (e.file() != file) Finding("error names " + e.file() + ", not the input: " + e.what());
      });
}

// For parsers that take a path: writes data to <a per-process temp
// dir>/name and returns the path. The directory is removed at exit.
inline std::filesystem::path WriteInput(std::string_view data, const std::string& name) {
  static const std::filesystem::path dir = [] {
    std::string pattern = (std::filesystem::temp_directory_path() / "calbench-fuzz-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) Finding("cannot create a temp directory");
    static std::string to_remove = pattern;
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(to_remove, ec);
    });
    return std::filesystem::path(pattern);
  }();
  const std::filesystem::path path = dir / name;
  // Removed, not truncated: ext4 flushes a file truncated and rewritten
  // (auto_da_alloc) on close, which makes each run wait for the disk.
  std::error_code ec;
  std::filesystem::remove(path, ec);
  std::ofstream out(path, std::ios::binary);
  out.write(data.data(), std::streamsize(data.size()));
  if (!out) Finding("cannot write " + path.string());
  return path;
}

}  // namespace calbench::fuzz
