// Fuzz target: the lens-model name parser (libcal/io/lens_model.cc), which
// reads the spline configuration out of a document's "lensmodel" string.
#include "libcal/io/lens_model.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::optional<int> count = calbench::LensModelIntrinsicsCount(calbench::fuzz::AsText(data, size));
  if (count && *count < 4) calbench::fuzz::Finding("a lens model with fewer than 4 intrinsics");
  return 0;
}
