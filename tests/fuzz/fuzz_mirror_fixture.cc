// Fuzz target: the mirror fixture loader (libcal/io/fixtures.cc).
#include <cmath>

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
        const MirrorFixture m = ParseMirror(json, file);
        if (!std::isfinite(m.board_thickness) || !std::isfinite(m.glass_thickness.value_or(0)) ||
            !std::isfinite(m.refractive_index.value_or(1))) {
          fuzz::Finding("an accepted mirror has a non-finite number");
        }
      },
      [&](const DocumentError& e) {
        if (e.file() != file) fuzz::Finding("error names " + e.file() + ", not the input: " + e.what());
      });
  return 0;
}
