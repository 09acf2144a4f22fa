#include "rigs/protocol/iso230_protocol.h"

#include <functional>
#include <map>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include "libcal/io/document_error.h"
#include "rigs/protocol/runner.h"

namespace calbench::rigs {

using nlohmann::json;

json ToJson(const Iso230Params& p) {
  return {{"axis", p.axis},         {"reference", p.reference}, {"targets", p.targets},
          {"cycles", p.cycles},     {"overrun", p.overrun},     {"speed", p.speed},
          {"dwell_s", p.dwell_s},   {"first", p.first},         {"last", p.last}};
}

namespace {

[[noreturn]] void BadParameter(const std::string& key, const json& j, const char* expected) {
  throw std::invalid_argument("ISO 230-2 parameters: \"" + key + "\" " +
                              (j.contains(key) ? "is " + DescribeValue(j.at(key)) : "missing") +
                              " (expected " + expected + ")");
}

int Count(const json& j, const std::string& key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number_integer() || *it < 2 || *it > 100000)
    BadParameter(key, j, "an integer >= 2");
  return it->get<int>();
}

double Number(const json& j, const std::string& key, bool (*ok)(double), const char* expected) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number() || !ok(it->get<double>())) BadParameter(key, j, expected);
  return it->get<double>();
}

}  // namespace

Iso230Params Iso230ParamsFromJson(const json& j) {
  if (!j.is_object()) throw std::invalid_argument("ISO 230-2 parameters: expected an object");
  Iso230Params p;
  for (const char* key : {"axis", "reference"})
    if (!j.contains(key) || !j.at(key).is_string()) BadParameter(key, j, "a device name");
  p.axis = j.at("axis").get<std::string>();
  p.reference = j.at("reference").get<std::string>();
  const auto positive = [](double v) { return v > 0; };
  const auto nonnegative = [](double v) { return v >= 0; };
  const auto any = [](double) { return true; };
  p.targets = Count(j, "targets");
  p.cycles = Count(j, "cycles");
  p.overrun = Number(j, "overrun", positive, "a number > 0");
  p.speed = Number(j, "speed", nonnegative, "a number >= 0");
  p.dwell_s = Number(j, "dwell_s", nonnegative, "a number >= 0");
  p.first = Number(j, "first", any, "a number");
  p.last = Number(j, "last", any, "a number");
  return p;
}

Iso230Params Iso230ParamsFromRunLog(const std::filesystem::path& runlog) {
  return ParseProtocolParameters(runlog, "iso230-2", "an ISO 230-2 test", Iso230ParamsFromJson);
}

Protocol MakeIso230Protocol(const Iso230Params& params, const Axis& axis) {
  Iso230Params p = params;
  if (!(p.first < p.last)) {
    const AxisLimits& l = axis.limits();
    const double max_overrun = (l.soft_max - l.soft_min) / 4;
    if (!(p.overrun > 0 && p.overrun < max_overrun)) {
      const char* unit = dynamic_cast<const RotaryAxis*>(&axis) ? "rad" : "mm";
      std::ostringstream m;
      m << "overrun " << p.overrun << " " << unit << " is outside the allowed range (0, "
        << max_overrun << ") " << unit << " for " << p.axis << ": the targets span its soft limits ["
        << l.soft_min << ", " << l.soft_max << "] less 2 x overrun at each end";
      throw std::invalid_argument(m.str());
    }
    p.first = l.soft_min + 2 * p.overrun;
    p.last = l.soft_max - 2 * p.overrun;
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

namespace {

// Names sample i in messages ("run log F: line N", or its step).
using SamplePlace = std::function<std::string(size_t i)>;

struct SampleKey {
  int target = 0, cycle = 0;
  bool up = true;
};

// The (target, approach, cycle) a sample's tags name; throws naming the sample.
SampleKey KeyOf(const json& tags, const Iso230Params& p, const std::string& place) {
  const auto bad = [&](const std::string& key, const std::string& expected) {
    throw std::invalid_argument(place + ": sample tags: \"" + key + "\" " +
                                (tags.contains(key) ? "is " + DescribeValue(tags.at(key)) : "missing") +
                                " (expected " + expected + ")");
  };
  const auto index = [&](const char* key, int n) {
    if (!tags.contains(key) || !tags.at(key).is_number_integer() || tags.at(key).get<int64_t>() < 0 ||
        tags.at(key).get<int64_t>() >= n)
      bad(key, "an integer in [0, " + std::to_string(n - 1) + "]");
    return tags.at(key).get<int>();
  };
  SampleKey k;
  k.target = index("target", p.targets);
  k.cycle = index("cycle", p.cycles);
  if (!tags.contains("approach") || (tags.at("approach") != "up" && tags.at("approach") != "down"))
    bad("approach", "\"up\" or \"down\"");
  k.up = tags.at("approach") == "up";
  if (!tags.contains("nominal") || !tags.at("nominal").is_number()) bad("nominal", "a number");
  return k;
}

std::vector<accuracy::TargetDeviations> Deviations(const std::vector<json>& samples,
                                                   const Iso230Params& p, const SamplePlace& place,
                                                   const std::string& source) {
  // (target, up?, cycle) -> deviation
  std::map<std::tuple<int, bool, int>, double> x;
  std::map<std::tuple<int, bool, int>, size_t> first_sample;
  std::map<int, double> nominal;
  for (size_t i = 0; i < samples.size(); ++i) {
    const json& s = samples[i];
    const json& t = s.at("tags");
    const SampleKey k = KeyOf(t, p, place(i));
    const auto key = std::make_tuple(k.target, k.up, k.cycle);
    if (!x.emplace(key, s.at("measured").get<double>() - t.at("nominal").get<double>()).second)
      throw std::invalid_argument(place(i) + ": ISO 230-2: target " + std::to_string(k.target) +
                                  (k.up ? " up" : " down") + ", cycle " + std::to_string(k.cycle) +
                                  " recorded twice (also " + place(first_sample.at(key)) + ")");
    first_sample[key] = i;
    nominal[k.target] = t.at("nominal").get<double>();
  }
  std::vector<accuracy::TargetDeviations> data(p.targets);
  for (int i = 0; i < p.targets; ++i) {
    data[i].target = nominal.count(i) ? nominal[i] : 0;
    for (int j = 0; j < p.cycles; ++j) {
      for (bool up : {true, false}) {
        const auto it = x.find({i, up, j});
        if (it == x.end())
          throw std::invalid_argument(source + "ISO 230-2: no sample for target " +
                                      std::to_string(i) + (up ? " up" : " down") + ", cycle " +
                                      std::to_string(j));
        (up ? data[i].up : data[i].down).push_back(it->second);
      }
    }
  }
  return data;
}

}  // namespace

accuracy::AxisFigures EvaluateIso230Samples(const std::vector<json>& samples,
                                            const Iso230Params& p) {
  return accuracy::EvaluateIso230(Deviations(
      samples, p, [&](size_t i) { return "sample of step " + samples[i].at("step").dump(); },
      ""));
}

accuracy::AxisFigures EvaluateIso230RunLog(const std::filesystem::path& runlog,
                                           const Iso230Params& p) {
  return accuracy::EvaluateIso230(Iso230RunLogDeviations(runlog, p));
}

std::vector<accuracy::TargetDeviations> Iso230RunLogDeviations(const std::filesystem::path& runlog,
                                                               const Iso230Params& p) {
  const RunLogContents c = ReadRunLog(runlog);
  std::vector<json> samples;
  std::vector<size_t> lines;
  for (size_t i = 0; i < c.records.size(); ++i) {
    if (c.records[i].at("type") != "sample") continue;
    samples.push_back(c.records[i]);
    lines.push_back(c.lines[i]);
  }
  return Deviations(
      samples, p, [&](size_t i) { return RunLogPlace(runlog, lines[i]); },
      "run log " + runlog.string() + ": ");
}

json FiguresToJson(const accuracy::AxisFigures& f, double k) {
  json targets = json::array();
  for (const accuracy::TargetFigures& t : f.targets)
    targets.push_back({{"target", t.target},          {"mean_up", k * t.mean_up},
                       {"mean_down", k * t.mean_down}, {"s_up", k * t.s_up},
                       {"mean", k * t.mean},           {"s_down", k * t.s_down},
                       {"reversal_B", k * t.reversal}, {"repeatability_R", k * t.repeatability},
                       {"repeatability_R_up", k * t.repeatability_up},
                       {"repeatability_R_down", k * t.repeatability_down}});
  return {{"A", k * f.accuracy},          {"A_up", k * f.accuracy_up},
          {"A_down", k * f.accuracy_down}, {"R", k * f.repeatability},
          {"R_up", k * f.repeatability_up}, {"R_down", k * f.repeatability_down},
          {"B", k * f.reversal},          {"B_mean", k * f.mean_reversal},
          {"E", k * f.systematic},        {"E_up", k * f.systematic_up},
          {"E_down", k * f.systematic_down}, {"M", k * f.mean_bidirectional},
          {"targets", targets}};
}

}  // namespace calbench::rigs
