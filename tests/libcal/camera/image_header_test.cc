// Header-only image sizes, and ReadImage refusing hostile sizes before it
// decodes (a decompression bomb, a 65535-wide strip).
#include "libcal/camera/image_header.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "libcal/camera/opencv_api.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;

fs::path Dir() {
  const fs::path d = fs::path(CALBENCH_BINARY_DIR) / "image_header_test";
  fs::create_directories(d);
  return d;
}

std::vector<unsigned char> Bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void Write(const fs::path& p, const std::vector<unsigned char>& b) {
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
}

void PutBigEndian(std::vector<unsigned char>* b, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) (*b)[at + std::size_t(i)] = (v >> (24 - 8 * i)) & 0xFF;
}

// CRC-32 of PNG chunks (ISO 3309), to forge a header libpng accepts.
std::uint32_t Crc32(const unsigned char* p, std::size_t n) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return c ^ 0xFFFFFFFFu;
}

ImageU8 Gradient(int w, int h) {
  ImageU8 im(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) im.at(x, y) = std::uint8_t((x * 7 + y * 3) % 256);
  return im;
}

TEST(ImageHeader, SizesOfEveryFormatOpenCvWrites) {
  const ImageU8 im = Gradient(37, 23);
  for (const char* ext : {".png", ".jpg", ".bmp", ".pgm", ".tif", ".webp"}) {
    const fs::path p = Dir() / (std::string("gradient") + ext);
    WriteImage(p.string(), im);
    const auto h = ReadImageHeaderSize(p.string());
    ASSERT_TRUE(h) << ext;
    EXPECT_EQ(h->width, 37) << ext;
    EXPECT_EQ(h->height, 23) << ext;
    const ImageU8 back = ReadImage(p.string());
    EXPECT_EQ(back.width, 37) << ext;
  }
}

TEST(ImageHeader, TruncatedOrForeignFilesHaveNoSize) {
  const fs::path png = Dir() / "gradient-cut.png";
  WriteImage(png.string(), Gradient(37, 23));
  std::vector<unsigned char> b = Bytes(png);
  b.resize(20);  // cut inside IHDR
  Write(png, b);
  EXPECT_FALSE(ReadImageHeaderSize(png.string()));
  std::ofstream(Dir() / "text.png") << "not an image";
  EXPECT_FALSE(ReadImageHeaderSize((Dir() / "text.png").string()));
  EXPECT_FALSE(ReadImageHeaderSize((Dir() / "missing.png").string()));
  EXPECT_THROW(ReadImage((Dir() / "text.png").string()), ImageFileError);
}

// A 389 kB PNG claiming 20000 x 20000 made cal-intrinsics allocate 11.9 GB
// and run for minutes. Forged here from a small PNG, once with the IHDR
// CRC left wrong and once fixed (so libpng would accept the header): both
// are refused from the header, with the file and the size named.
TEST(ImageHeader, DecompressionBombIsRefusedBeforeDecoding) {
  const fs::path small = Dir() / "small.png";
  WriteImage(small.string(), Gradient(64, 64));
  for (const bool fix_crc : {false, true}) {
    std::vector<unsigned char> b = Bytes(small);
    PutBigEndian(&b, 16, 20000);
    PutBigEndian(&b, 20, 20000);
    if (fix_crc) PutBigEndian(&b, 29, Crc32(&b[12], 17));  // "IHDR" + 13 data bytes
    const fs::path bomb = Dir() / (fix_crc ? "bomb-crc.png" : "bomb.png");
    Write(bomb, b);
    try {
      ReadImage(bomb.string());
      FAIL() << "bomb accepted";
    } catch (const ImageFileError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(bomb.string()), std::string::npos) << m;
      EXPECT_NE(m.find("20000 x 20000"), std::string::npos) << m;
      EXPECT_NE(m.find("refused before decoding"), std::string::npos) << m;
    }
  }
}

TEST(ImageHeader, ExtremeStripIsRefusedAndTinyImageIsRead) {
  const fs::path strip = Dir() / "strip.png";
  WriteImage(strip.string(), ImageU8(65535, 1, 128));
  try {
    ReadImage(strip.string());
    FAIL() << "65535 x 1 accepted";
  } catch (const ImageFileError& e) {
    EXPECT_NE(std::string(e.what()).find("65535 x 1"), std::string::npos) << e.what();
  }
  // 1 x 1 is a legal image; detection refuses it (detection_test.cc).
  const fs::path dot = Dir() / "dot.png";
  WriteImage(dot.string(), ImageU8(1, 1, 7));
  EXPECT_EQ(ReadImage(dot.string()).width, 1);
}

TEST(ImageHeader, SizeLimits) {
  EXPECT_EQ(ImageSizeRefusal(1920, 1080), "");
  EXPECT_EQ(ImageSizeRefusal(kMaxImageSide, 6000), "");
  EXPECT_NE(ImageSizeRefusal(kMaxImageSide + 1, 10), "");
  EXPECT_NE(ImageSizeRefusal(12000, 12000), "");  // 144 megapixels
  EXPECT_NE(ImageSizeRefusal(0, 10), "");
}

}  // namespace
}  // namespace calbench
