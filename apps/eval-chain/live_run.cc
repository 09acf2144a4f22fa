#include "apps/eval-chain/live_run.h"

#include <unistd.h>

#include <algorithm>

#include "rigs/protocol/grid_protocol.h"
#include "rigs/protocol/pivot_protocol.h"
#include "rigs/protocol/robot_chain_protocol.h"
#include "rigs/protocol/stage_steps_protocol.h"

namespace calbench::evalchain {
namespace fs = std::filesystem;

std::string OptionOf(Calibration c) {
  switch (c) {
    case Calibration::kCameraIntrinsics: return "--camera";
    case Calibration::kCameraToTransducer: return "--camera-to-transducer";
    case Calibration::kImageToTransducer: return "--image-to-transducer";
    case Calibration::kMarkerShape: return "--marker-shape";
  }
  return "";
}

std::string DescriptionOf(Calibration c) {
  switch (c) {
    case Calibration::kCameraIntrinsics: return "the tracking camera's model (cal-intrinsics)";
    case Calibration::kCameraToTransducer: return "the camera-to-transducer document (cal-mirror)";
    case Calibration::kImageToTransducer: return "the image-to-transducer document (cal-wedge)";
    case Calibration::kMarkerShape: return "the marker-shape document (cal-marker calibrate)";
  }
  return "";
}

const std::vector<LiveProtocol>& LiveProtocols() {
  using C = Calibration;
  static const std::vector<LiveProtocol> protocols = {
      {chain::ChainProtocol::kStageSteps, rigs::RunStageStepsProtocol,
       {C::kCameraIntrinsics, C::kCameraToTransducer, C::kImageToTransducer}, {}},
      {chain::ChainProtocol::kGrid, rigs::RunGridProtocol, {C::kCameraIntrinsics, C::kCameraToTransducer}, {}},
      {chain::ChainProtocol::kPivot, rigs::RunPivotProtocol, {C::kCameraIntrinsics, C::kCameraToTransducer}, {}},
      {chain::ChainProtocol::kRobotChain, rigs::RunRobotChainProtocol, {},
       {{Calibration::kMarkerShape, "the marker tracker uses the design's nominal shape (no shape calibration)"}}},
  };
  return protocols;
}

const LiveProtocol* FindLiveProtocol(chain::ChainProtocol p) {
  const auto& all = LiveProtocols();
  const auto it = std::find_if(all.begin(), all.end(), [&](const LiveProtocol& l) { return l.protocol == p; });
  return it == all.end() ? nullptr : &*it;
}

const fs::path& PathOf(const rigs::ChainCalibrations& given, Calibration c) {
  switch (c) {
    case Calibration::kCameraIntrinsics: return given.camera_intrinsics;
    case Calibration::kCameraToTransducer: return given.camera_to_transducer;
    case Calibration::kImageToTransducer: return given.image_to_transducer;
    case Calibration::kMarkerShape: break;
  }
  return given.marker_shape;
}

std::vector<std::string> CheckCalibrations(const LiveProtocol& protocol, const rigs::ChainCalibrations& given) {
  const std::string name(chain::ToString(protocol.protocol));
  std::vector<std::string> notes;
  for (Calibration c : {Calibration::kCameraIntrinsics, Calibration::kCameraToTransducer,
                        Calibration::kImageToTransducer, Calibration::kMarkerShape}) {
    const fs::path& p = PathOf(given, c);
    const bool needed = std::find(protocol.needs.begin(), protocol.needs.end(), c) != protocol.needs.end();
    const auto optional = std::find_if(protocol.optional.begin(), protocol.optional.end(),
                                       [&](const auto& o) { return o.first == c; });
    if (p.empty()) {
      if (needed)
        throw RunArgumentError("the " + name + " protocol needs " + OptionOf(c) + " FILE: " + DescriptionOf(c) +
                               " its tracker loads (never the twin's truth)");
      if (optional != protocol.optional.end()) notes.push_back("no " + OptionOf(c) + ": " + optional->second);
      continue;
    }
    if (!fs::is_regular_file(p) || ::access(p.c_str(), R_OK) != 0)
      throw RunArgumentError(OptionOf(c) + " " + p.string() + ": no such readable file; give " + DescriptionOf(c));
    if (!needed && optional == protocol.optional.end()) notes.push_back(OptionOf(c) + " " + p.string() + ": not used by the " + name + " protocol");
  }
  return notes;
}

nlohmann::json ParseSettings(const std::vector<std::string>& settings) {
  nlohmann::json out = nlohmann::json::object();
  for (const std::string& s : settings) {
    const size_t eq = s.find('=');
    if (eq == std::string::npos || eq == 0)
      throw RunArgumentError("--set " + s + ": give key=value (a parameter of the protocol's bench section)");
    const std::string key = s.substr(0, eq), text = s.substr(eq + 1);
    nlohmann::json value = nlohmann::json::parse(text, nullptr, false);
    if (value.is_discarded()) value = text;
    std::string pointer;
    for (size_t start = 0; start <= key.size();) {
      const size_t dot = std::min(key.find('.', start), key.size());
      if (dot == start) throw RunArgumentError("--set " + s + ": an empty name in the key " + key);
      std::string name = key.substr(start, dot - start);
      for (size_t i = 0; (i = name.find_first_of("~/", i)) != std::string::npos; i += 2)
        name.replace(i, 1, name[i] == '~' ? "~0" : "~1");
      pointer += "/" + name;
      start = dot + 1;
    }
    const nlohmann::json::json_pointer where(pointer);
    try {
      if (out.contains(where)) throw RunArgumentError("--set " + key + " is given twice");
      out[where] = value;
    } catch (const nlohmann::json::exception&) {
      throw RunArgumentError("--set " + s + ": " + key + " is inside a setting given as a value");
    }
  }
  return out;
}

}  // namespace calbench::evalchain
