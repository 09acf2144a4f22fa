// Fuzz target: the target fixture loader (chessboards, aprilgrids;
// libcal/io/fixtures.cc). The input is named after its own "id", so that
// mutations get past the id check to the geometry.
#include "libcal/io/fixtures.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  fuzz::FuzzFixture(data, size, [](const nlohmann::json& json, const std::string& file) {
    const Target target = ParseTarget(json, file);
    // The geometry of an accepted target must be usable.
    const std::vector<TargetPoint> points = TargetPoints(target);
    if (points.empty()) fuzz::Finding("an accepted target has no points");
    for (const TargetPoint& p : points) {
      if (!p.position.allFinite()) fuzz::Finding("an accepted target has a non-finite point");
    }
  });
  return 0;
}
