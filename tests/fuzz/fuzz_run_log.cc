// Fuzz target: the ISO 230-2 run log reader (rigs/protocol/run_log.cc and
// the record readers of runner.cc that --resume and reports use).
// Documented to throw RunLogError naming the file. Crashes only, see
// Contract.
#include "rigs/protocol/run_log.h"
#include "rigs/protocol/runner.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const std::filesystem::path file = fuzz::WriteInput(fuzz::AsText(data, size), "run.jsonl");
  fuzz::ExpectOnly<rigs::RunLogError>(
      [&] {
        rigs::ReadRunLog(file);
        rigs::ReadSamples(file);
        rigs::ReadStartRecord(file);
      },
      [](const auto&) {}, fuzz::Contract::kCrashesOnly);
  return 0;
}
