// Fuzz target: the MetaImage reader (libcal/io/metaimage.cc). Every input is
// either a MetaImageError naming the input (or the raw file its header
// names) or an image whose data matches its DimSize, with positive finite
// spacings and a finite offset; a header's sizes never allocate beyond what
// the file can hold.
#include <cmath>

#include "libcal/io/metaimage.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const std::filesystem::path path = fuzz::WriteInput(fuzz::AsText(data, size), "fuzz.mha");
  fuzz::ExpectOnly<MetaImageError>(
      [&] {
        const MetaImage image = ReadMetaImage(path.string());
        std::size_t count = 1;
        for (int a = 0; a < 3; ++a) {
          if (image.dim_size[a] < 1) fuzz::Finding("accepted a DimSize < 1");
          count *= std::size_t(image.dim_size[a]);
        }
        if (image.data.size() != count) fuzz::Finding("accepted data that does not match DimSize");
        if (!image.spacing.allFinite() || (image.spacing.array() <= 0).any() || !image.offset.allFinite()) {
          fuzz::Finding("accepted a spacing <= 0 or a non-finite spacing or offset");
        }
      },
      [&](const MetaImageError& e) {
        if (e.file().empty() || std::string(e.what()).find(e.file()) != 0) {
          fuzz::Finding("error does not start with the file it names: " + std::string(e.what()));
        }
      });
  return 0;
}
