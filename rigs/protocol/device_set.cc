#include "rigs/protocol/device_set.h"

namespace calbench::rigs {

namespace {
template <class Map>
auto& Find(const Map& map, const std::string& name, const char* kind) {
  const auto it = map.find(name);
  if (it == map.end()) throw DeviceError(name, std::string("no such ") + kind + " on this bench");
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
  if (it == d.end()) throw DeviceError(name, "no such device on this bench");
  return *it->second;
}

}  // namespace calbench::rigs
