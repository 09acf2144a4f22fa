#include "libcal/io/provenance.h"

#include <gtest/gtest.h>

#include "libcal/io/sha256.h"
#include "libcal/io/utc_time.h"
#include "tests/libcal/io/sample_document.h"
#include "tests/libcal/io/test_util.h"

namespace calbench {
namespace {

using ::calbench::testing::TempDir;
using ::calbench::testing::WriteFile;

ProvenanceRequest Request(const TempDir& dir) {
  WriteFile(dir / "images.txt", "frame list");
  WriteFile(dir / "tracker.csv", "t,x,y,z\n");
  ProvenanceRequest request;
  request.tool = "calbench-test";
  request.operator_name = "tester";
  request.inputs = {dir / "images.txt", dir / "tracker.csv"};
  request.fixture_ids = {"chessboard-9x6-25mm"};
  const char* argv[] = {"calbench-test", "--in", "images.txt"};
  request.command_line = CommandLine(3, argv);
  return request;
}

TEST(Provenance, FillsTimeHashesAndBuildInfo) {
  TempDir dir;
  const ProvenanceRequest request = Request(dir);
  const Provenance p = MakeProvenance(request, std::chrono::system_clock::time_point{std::chrono::seconds(1797130030)});
  EXPECT_EQ(p.tool, "calbench-test");
  EXPECT_EQ(p.tool_version, ProvenanceRequest::CalbenchVersion());
  EXPECT_FALSE(p.tool_version.empty());
  EXPECT_EQ(p.git_hash, BuildGitHash());
  EXPECT_FALSE(p.git_hash.empty());
  EXPECT_EQ(p.utc_time, "2026-12-13T02:47:10Z");
  EXPECT_EQ(p.operator_name, "tester");
  EXPECT_EQ(p.host, LocalHostName());
  EXPECT_FALSE(p.host.empty());
  ASSERT_EQ(p.inputs.size(), 2u);
  EXPECT_EQ(p.inputs[0].path, (dir / "images.txt").string());
  EXPECT_EQ(p.inputs[0].sha256, Sha256Hex("frame list"));
  EXPECT_EQ(p.inputs[1].sha256, Sha256Hex("t,x,y,z\n"));
  EXPECT_EQ(p.fixture_ids, request.fixture_ids);
  EXPECT_EQ(p.command_line, (std::vector<std::string>{"calbench-test", "--in", "images.txt"}));
}

TEST(Provenance, DefaultTimeIsNow) {
  TempDir dir;
  const auto before = std::chrono::system_clock::now();
  const Provenance p = MakeProvenance(Request(dir));
  const auto after = std::chrono::system_clock::now();
  EXPECT_GE(p.utc_time, FormatUtcIso8601(before));  // ISO-8601 sorts chronologically
  EXPECT_LE(p.utc_time, FormatUtcIso8601(after));
}

TEST(Provenance, UnreadableInputIsAnError) {
  TempDir dir;
  ProvenanceRequest request = Request(dir);
  request.inputs.push_back(dir / "missing.bin");
  EXPECT_THROW(MakeProvenance(request), FileReadError);
}

TEST(Provenance, IsAcceptedByTheDocumentReader) {
  TempDir dir;
  CalibrationDocument doc = ::calbench::testing::SampleDocument();
  doc.provenance = MakeProvenance(Request(dir));
  EXPECT_EQ(ParseDocument(SerializeDocument(doc)).provenance.inputs[1].sha256, Sha256Hex("t,x,y,z\n"));
}

TEST(Provenance, ChangedInputsDetectsEditsAndDeletions) {
  TempDir dir;
  const Provenance p = MakeProvenance(Request(dir));
  EXPECT_TRUE(ChangedInputs(p).empty());
  WriteFile(dir / "tracker.csv", "t,x,y,z\n1,2,3,4\n");
  ASSERT_EQ(ChangedInputs(p).size(), 1u);
  EXPECT_EQ(ChangedInputs(p)[0].path, (dir / "tracker.csv").string());
  std::filesystem::remove(dir / "images.txt");
  EXPECT_EQ(ChangedInputs(p).size(), 2u);
}

}  // namespace
}  // namespace calbench
