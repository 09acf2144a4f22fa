#include "libcal/io/lens_model.h"

#include <array>
#include <charconv>
#include <limits>
#include <utility>

namespace calbench {
namespace {

constexpr std::array<std::pair<std::string_view, int>, 9> kFixedModels = {{
    {"LENSMODEL_PINHOLE", 4},
    {"LENSMODEL_STEREOGRAPHIC", 4},
    {"LENSMODEL_LONLAT", 4},
    {"LENSMODEL_LATLON", 4},
    {"LENSMODEL_OPENCV4", 8},
    {"LENSMODEL_OPENCV5", 9},
    {"LENSMODEL_OPENCV8", 12},
    {"LENSMODEL_OPENCV12", 16},
    {"LENSMODEL_CAHVOR", 9},
}};

constexpr std::string_view kSplinedPrefix = "LENSMODEL_SPLINED_STEREOGRAPHIC_";

// Consumes "<key>=<positive integer>" from the front of *s; mrcal stores
// these as uint16_t, hence the bound.
std::optional<int> ConsumeField(std::string_view* s, std::string_view key) {
  if (!s->starts_with(key) || s->size() <= key.size() || (*s)[key.size()] != '=') {
    return std::nullopt;
  }
  s->remove_prefix(key.size() + 1);
  int value = 0;
  const auto [end, ec] = std::from_chars(s->data(), s->data() + s->size(), value);
  const std::size_t used = std::size_t(end - s->data());
  // from_chars accepts leading zeros; mrcal never writes them, so a name
  // with them is not one mrcal produced.
  if (ec != std::errc() || used == 0 || (*s)[0] == '0' || value < 1 || value > 65535) {
    return std::nullopt;
  }
  s->remove_prefix(used);
  return value;
}

bool ConsumeSeparator(std::string_view* s) {
  if (s->empty() || s->front() != '_') return false;
  s->remove_prefix(1);
  return true;
}

std::optional<int> SplinedCount(std::string_view config) {
  const std::optional<int> order = ConsumeField(&config, "order");
  if (!order || (*order != 2 && *order != 3) || !ConsumeSeparator(&config)) return std::nullopt;
  const std::optional<int> nx = ConsumeField(&config, "Nx");
  if (!nx || !ConsumeSeparator(&config)) return std::nullopt;
  const std::optional<int> ny = ConsumeField(&config, "Ny");
  if (!ny || !ConsumeSeparator(&config)) return std::nullopt;
  const std::optional<int> fov = ConsumeField(&config, "fov_x_deg");
  if (!fov || !config.empty()) return std::nullopt;
  // 2 * 65535 * 65535 overflows an int: no real spline is that fine.
  const long long count = 4 + 2LL * *nx * *ny;
  if (count > std::numeric_limits<int>::max()) return std::nullopt;
  return int(count);
}

}  // namespace

std::optional<int> LensModelIntrinsicsCount(std::string_view lensmodel) {
  for (const auto& [name, count] : kFixedModels) {
    if (lensmodel == name) return count;
  }
  if (lensmodel.starts_with(kSplinedPrefix)) {
    return SplinedCount(lensmodel.substr(kSplinedPrefix.size()));
  }
  return std::nullopt;
}

std::string SupportedLensModelsDescription() {
  std::string out;
  for (const auto& [name, count] : kFixedModels) {
    out += std::string(name) + " (" + std::to_string(count) + "), ";
  }
  out += "LENSMODEL_SPLINED_STEREOGRAPHIC_order=O_Nx=X_Ny=Y_fov_x_deg=F (4+2*X*Y)";
  return out;
}

}  // namespace calbench
