// How the session seed (--seed) reaches every simulated rig. The camera
// stage uses it directly (poses and sensor noise). The mirror and axis
// stages run their tools on a copy of the shipped bench file written into
// the session folder, in which every member named "seed" (pose generators,
// sensor noise, each simulated device's noise) is derived from the session
// seed: seed 1 keeps the shipped values, so a default session reproduces the
// shipped benches; seed s adds 1000 (s - 1), which keeps the devices' seeds
// distinct from each other.
#pragma once

#include <cstdint>
#include <filesystem>

#include <nlohmann/json.hpp>

namespace calbench::session {

// The bench with every "seed" member derived from session_seed; *seeds
// records each one (JSON Pointer -> value). Throws std::runtime_error if a
// seed member is not a non-negative integer.
nlohmann::json ReseedBench(nlohmann::json bench, std::uint64_t session_seed, nlohmann::json* seeds);

// Reads the shipped bench file, reseeds it and writes it to out_file (a new
// file); returns out_file. *seeds gets {"bench": <shipped file name>, pointer: value...}.
std::filesystem::path WriteSeededBench(const std::filesystem::path& shipped,
                                       const std::filesystem::path& out_file,
                                       std::uint64_t session_seed, nlohmann::json* seeds);

}  // namespace calbench::session
