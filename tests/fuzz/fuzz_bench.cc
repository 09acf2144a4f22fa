// Fuzz target: the bench loader (rigs/protocol/bench.cc), without
// configuring the devices (no hardware is touched). Documented to throw
// BenchError naming the file. Crashes only, see Contract.
#include "rigs/protocol/bench.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const std::filesystem::path file = fuzz::WriteInput(fuzz::AsText(data, size), "sim-default.json");
  rigs::BenchOptions options;
  options.configure = false;
  fuzz::ExpectOnly<rigs::BenchError>([&] { rigs::LoadBench(file, options); }, [](const auto&) {},
                                     fuzz::Contract::kCrashesOnly);
  return 0;
}
