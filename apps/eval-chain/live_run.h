// eval-chain run: the live protocols this build has, the calibration
// documents each one needs, and the request the app hands them
// (rigs/protocol/chain_run.h).
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/chain/chain_log.h"
#include "rigs/protocol/chain_run.h"

namespace calbench::evalchain {

// A bad argument of `run` (exit 2); what() names the option.
class RunArgumentError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One calibration a protocol's trackers load.
enum class Calibration { kCameraIntrinsics, kCameraToTransducer, kImageToTransducer, kMarkerShape };
// The option that gives it ("--camera") and what it is ("cal-intrinsics' camera model").
std::string OptionOf(Calibration c);
std::string DescriptionOf(Calibration c);

struct LiveProtocol {
  chain::ChainProtocol protocol;
  std::function<rigs::ChainRunResult(const rigs::ChainRunRequest&)> run;
  std::vector<Calibration> needs;  // refused without
  // Used when given; without, the note says what the tracker does instead.
  std::vector<std::pair<Calibration, std::string>> optional;
};

// The protocols that run live in this build (the others only evaluate).
const std::vector<LiveProtocol>& LiveProtocols();
const LiveProtocol* FindLiveProtocol(chain::ChainProtocol p);

// The path given for c in the request ("" when not given).
const std::filesystem::path& PathOf(const rigs::ChainCalibrations& given, Calibration c);

// Refuses (RunArgumentError naming the option) a calibration the protocol
// needs that is not given or is not a readable file, and a given one that
// is not a readable file. Returns one note per given calibration the
// protocol does not use and per optional one not given.
std::vector<std::string> CheckCalibrations(const LiveProtocol& protocol, const rigs::ChainCalibrations& given);

// --set key=value ... as the protocol's parameter overrides: the value is
// read as JSON when it is JSON (numbers, true/false, arrays), else as a
// string; a dotted key sets a member of a nested object ("noise.sigma=0.1").
// Throws RunArgumentError for a setting without '=', an empty key, or a
// key given twice.
nlohmann::json ParseSettings(const std::vector<std::string>& settings);

}  // namespace calbench::evalchain
