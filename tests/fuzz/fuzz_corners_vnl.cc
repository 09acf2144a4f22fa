// Fuzz target: mrcal corners.vnl reader (libcal/intrinsics/corners_vnl.cc,
// owned by cal-intrinsics), for a 10 x 7 board. Documented to throw
// CornersFileError ("<file>:<line>: ..."). Crashes only, see Contract.
//
// Known: a level >= 32 is shifted by 32+ bits (undefined behaviour, found
// by UBSan); the seed corpus has no such level until that is fixed.
#include <sstream>

#include "libcal/intrinsics/corners_vnl.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const std::string source = "fuzz-corners.vnl";
  std::istringstream in{std::string(fuzz::AsText(data, size))};
  fuzz::ExpectOnly<CornersFileError>(
      [&] { ReadCornersVnl(in, 70, ImagerSize{1288, 964}, source); },
      [&](const CornersFileError& e) {
        if (std::string_view(e.what()).substr(0, source.size()) != source) {
          fuzz::Finding(std::string("error does not name the input: ") + e.what());
        }
      },
      fuzz::Contract::kCrashesOnly);
  return 0;
}
