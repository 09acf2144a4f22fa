#include "libcal/io/sha256.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/libcal/io/test_util.h"

namespace calbench {
namespace {

using ::calbench::testing::TempDir;
using ::calbench::testing::WriteFile;
using ::testing::HasSubstr;

// FIPS 180-2 test vectors.
TEST(Sha256, KnownVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Sha256, FileSpanningManyReadChunks) {
  // One million 'a' (FIPS vector) is 15+ chunks of the 64 KiB read buffer
  // and not a multiple of it, so it exercises the streaming loop's tail.
  TempDir dir;
  WriteFile(dir / "a.bin", std::string(1000000, 'a'));
  EXPECT_EQ(Sha256File(dir / "a.bin"),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, FileMatchesBytesIncludingNulAndExactChunkSize) {
  TempDir dir;
  std::string data(1 << 16, '\0');
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = char(i * 7);
  WriteFile(dir / "chunk.bin", data);
  EXPECT_EQ(Sha256File(dir / "chunk.bin"), Sha256Hex(data));
  WriteFile(dir / "empty.bin", "");
  EXPECT_EQ(Sha256File(dir / "empty.bin"), Sha256Hex(""));
}

TEST(Sha256, MissingFileIsAClearError) {
  TempDir dir;
  try {
    Sha256File(dir / "absent.png");
    FAIL();
  } catch (const FileReadError& e) {
    EXPECT_EQ(e.path(), dir / "absent.png");
    EXPECT_THAT(e.what(), HasSubstr((dir / "absent.png").string()));
  }
}

TEST(Sha256, DirectoryIsNotHashed) {
  TempDir dir;
  try {
    Sha256File(dir.path());
    FAIL();
  } catch (const FileReadError& e) {
    EXPECT_THAT(e.what(), HasSubstr("not a regular file"));
  }
}

TEST(Sha256, UnreadableFileIsAClearError) {
  if (::geteuid() == 0) GTEST_SKIP() << "root reads files regardless of permissions";
  TempDir dir;
  WriteFile(dir / "secret", "x");
  std::filesystem::permissions(dir / "secret", std::filesystem::perms::none);
  try {
    Sha256File(dir / "secret");
    FAIL();
  } catch (const FileReadError& e) {
    EXPECT_THAT(e.what(), HasSubstr("secret"));
  }
}

}  // namespace
}  // namespace calbench
