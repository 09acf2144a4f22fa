// Fuzz target: the transducer fixture loader (apps/cal-mirror/inputs.cc,
// owned by cal-mirror; documented to throw std::runtime_error naming the
// file). Crashes only, see Contract.
#include "apps/cal-mirror/inputs.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const std::filesystem::path file = fuzz::WriteInput(fuzz::AsText(data, size), "transducer-sim-linear.json");
  fuzz::ExpectOnly<std::runtime_error>([&] { LoadTransducerFixture(file); }, [](const auto&) {},
                                       fuzz::Contract::kCrashesOnly);
  return 0;
}
