// Fuzz target: the mirror fixture loader (libcal/io/fixtures.cc).
#include <cmath>

#include "libcal/io/fixtures.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  fuzz::FuzzFixture(data, size, [](const nlohmann::json& json, const std::string& file) {
    const MirrorFixture m = ParseMirror(json, file);
    if (!std::isfinite(m.board_thickness) || !std::isfinite(m.glass_thickness.value_or(0)) ||
        !std::isfinite(m.refractive_index.value_or(1))) {
      fuzz::Finding("an accepted mirror has a non-finite number");
    }
  });
  return 0;
}
