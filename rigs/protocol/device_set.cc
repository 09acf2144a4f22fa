#include "rigs/protocol/device_set.h"

namespace calbench::rigs {

namespace {
// "no such axis on this bench (there are: a, b)".
template <class Map>
std::string NotFound(const Map& map, const std::string& kind) {
  std::string names;
  for (const auto& entry : map) names += (names.empty() ? "" : ", ") + entry.first;
  return "no such " + kind + " on this bench (" +
         (names.empty() ? "it has none" : "there are: " + names) + ")";
}

template <class Map>
auto& Find(const Map& map, const std::string& name, const char* kind) {
  const auto it = map.find(name);
  if (it == map.end()) throw DeviceError(name, NotFound(map, kind));
  return *it->second;
}
}  // namespace

Axis& DeviceSet::axis(const std::string& name) const { return Find(axes, name, "axis"); }

PositionReference& DeviceSet::reference(const std::string& name) const {
  return Find(references, name, "reference measurement");
}

std::map<std::string, Device*> DeviceSet::all() const {
  std::map<std::string, Device*> d;
  for (const auto& [n, p] : axes) d[n] = p.get();
  for (const auto& [n, p] : robots) d[n] = p.get();
  for (const auto& [n, p] : references) d[n] = p.get();
  for (const auto& [n, p] : lines) d[n] = p.get();
  return d;
}

bool DeviceSet::has(const std::string& name) const { return all().count(name) > 0; }

Device& DeviceSet::device(const std::string& name) const {
  const auto d = all();
  const auto it = d.find(name);
  if (it == d.end()) throw DeviceError(name, NotFound(d, "device"));
  return *it->second;
}

}  // namespace calbench::rigs
