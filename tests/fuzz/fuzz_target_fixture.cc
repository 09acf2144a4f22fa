// Fuzz target: the target fixture loader (chessboards, aprilgrids;
// libcal/io/fixtures.cc). The input is named after its own "id", so that
// mutations get past the id check to the geometry.
#include "libcal/io/document_error.h"
#include "libcal/io/fixtures.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  std::string file = "fuzz-fixture.json";
  fuzz::ExpectOnly<DocumentError>(
      [&] {
        const nlohmann::json json = ParseJsonText(fuzz::AsText(data, size), file);
        file = fuzz::FixtureFileName(json);
        const Target target = ParseTarget(json, file);
        // The geometry of an accepted target must be usable.
        const std::vector<TargetPoint> points = TargetPoints(target);
        if (points.empty()) fuzz::Finding("an accepted target has no points");
        for (const TargetPoint& p : points) {
          if (!p.position.allFinite()) fuzz::Finding("an accepted target has a non-finite point");
        }
      },
      [&](const DocumentError& e) {
        if (e.file() != file) fuzz::Finding("error names " + e.file() + ", not the input: " + e.what());
      });
  return 0;
}
