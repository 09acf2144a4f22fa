// Fuzz target: the calibration document reader (libcal/io). Every input is
// either a DocumentError naming the source or a document that the writer
// serialises and the reader reads back to the same bytes.
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"
#include "tests/fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const std::string source = "fuzz-document.json";
  fuzz::ExpectOnly<DocumentError>(
      [&] {
        const CalibrationDocument doc = ParseDocument(fuzz::AsText(data, size), source);
        const std::string text = SerializeDocument(doc);
        if (SerializeDocument(ParseDocument(text, "rewritten.json")) != text) {
          fuzz::Finding("an accepted document does not survive write + read unchanged");
        }
      },
      [&](const DocumentError& e) {
        if (e.file() != source) fuzz::Finding("error names " + e.file() + ", not the input: " + e.what());
      });
  return 0;
}
