#include "rigs/protocol/iso230_protocol.h"

#include <map>
#include <stdexcept>
#include <tuple>

namespace calbench::rigs {

using nlohmann::json;

json ToJson(const Iso230Params& p) {
  return {{"axis", p.axis},         {"reference", p.reference}, {"targets", p.targets},
          {"cycles", p.cycles},     {"overrun", p.overrun},     {"speed", p.speed},
          {"dwell_s", p.dwell_s},   {"first", p.first},         {"last", p.last}};
}

Iso230Params Iso230ParamsFromJson(const json& j) {
  Iso230Params p;
  j.at("axis").get_to(p.axis);
  j.at("reference").get_to(p.reference);
  j.at("targets").get_to(p.targets);
  j.at("cycles").get_to(p.cycles);
  j.at("overrun").get_to(p.overrun);
  j.at("speed").get_to(p.speed);
  j.at("dwell_s").get_to(p.dwell_s);
  j.at("first").get_to(p.first);
  j.at("last").get_to(p.last);
  return p;
}

Protocol MakeIso230Protocol(const Iso230Params& params, const Axis& axis) {
  Iso230Params p = params;
  if (!(p.first < p.last)) {
    p.first = axis.limits().soft_min + 2 * p.overrun;
    p.last = axis.limits().soft_max - 2 * p.overrun;
  }
  Protocol proto{"iso230-2", ToJson(p), {}};
  auto& steps = proto.steps;
  steps.push_back({.kind = StepKind::home, .device = p.axis});
  const std::vector<double> targets = accuracy::Iso230Targets(p.first, p.last, p.targets);
  for (const accuracy::CycleStop& s : accuracy::Iso230Cycle(targets, p.cycles, p.overrun)) {
    steps.push_back({.kind = StepKind::move, .device = p.axis, .target = s.position, .speed = p.speed});
    if (s.target < 0) {
      steps.push_back({.kind = StepKind::checkpoint, .text = "reversal"});
      continue;
    }
    steps.push_back({.kind = StepKind::settle, .duration_s = p.dwell_s});
    const char* dir = s.approach == accuracy::Approach::up ? "up" : "down";
    steps.push_back({.kind = StepKind::acquire,
                     .device = p.reference,
                     .axis = p.axis,
                     .tags = {{"cycle", s.cycle}, {"target", s.target}, {"approach", dir},
                              {"nominal", s.position}}});
  }
  steps.push_back({.kind = StepKind::checkpoint, .text = "done"});
  return proto;
}

accuracy::AxisFigures EvaluateIso230Samples(const std::vector<json>& samples,
                                            const Iso230Params& p) {
  // (target, up?, cycle) -> deviation
  std::map<std::tuple<int, bool, int>, double> x;
  std::map<int, double> nominal;
  for (const json& s : samples) {
    const json& t = s.at("tags");
    const auto key = std::make_tuple(t.at("target").get<int>(), t.at("approach") == "up",
                                     t.at("cycle").get<int>());
    if (!x.emplace(key, s.at("measured").get<double>() - t.at("nominal").get<double>()).second)
      throw std::invalid_argument("ISO 230-2: sample recorded twice (step " +
                                  s.at("step").dump() + ")");
    nominal[std::get<0>(key)] = t.at("nominal").get<double>();
  }
  std::vector<accuracy::TargetDeviations> data(p.targets);
  for (int i = 0; i < p.targets; ++i) {
    data[i].target = nominal.count(i) ? nominal[i] : 0;
    for (int j = 0; j < p.cycles; ++j) {
      for (bool up : {true, false}) {
        const auto it = x.find({i, up, j});
        if (it == x.end())
          throw std::invalid_argument("ISO 230-2: no sample for target " + std::to_string(i) +
                                      (up ? " up" : " down") + ", cycle " + std::to_string(j));
        (up ? data[i].up : data[i].down).push_back(it->second);
      }
    }
  }
  if (x.size() != static_cast<size_t>(2 * p.targets * p.cycles))
    throw std::invalid_argument("ISO 230-2: samples outside the planned targets/cycles");
  return accuracy::EvaluateIso230(data);
}

json FiguresToJson(const accuracy::AxisFigures& f, double k) {
  json targets = json::array();
  for (const accuracy::TargetFigures& t : f.targets)
    targets.push_back({{"target", t.target},          {"mean_up", k * t.mean_up},
                       {"mean_down", k * t.mean_down}, {"s_up", k * t.s_up},
                       {"s_down", k * t.s_down},       {"reversal_B", k * t.reversal},
                       {"repeatability_R", k * t.repeatability}});
  return {{"A", k * f.accuracy},          {"A_up", k * f.accuracy_up},
          {"A_down", k * f.accuracy_down}, {"R", k * f.repeatability},
          {"R_up", k * f.repeatability_up}, {"R_down", k * f.repeatability_down},
          {"B", k * f.reversal},          {"B_mean", k * f.mean_reversal},
          {"E", k * f.systematic},        {"E_up", k * f.systematic_up},
          {"E_down", k * f.systematic_down}, {"M", k * f.mean_bidirectional},
          {"targets", targets}};
}

}  // namespace calbench::rigs
