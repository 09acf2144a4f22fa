#include "libcal/camera/image_header.h"

#include <array>
#include <cctype>
#include <cstdint>
#include <fstream>
#include <vector>

namespace calbench {
namespace {

using Bytes = std::vector<unsigned char>;

Bytes ReadPrefix(std::ifstream& in, std::size_t n) {
  Bytes b(n);
  in.read(reinterpret_cast<char*>(b.data()), std::streamsize(n));
  b.resize(std::size_t(in.gcount()));
  return b;
}

std::uint32_t BigEndian(const Bytes& b, std::size_t at, int n) {
  std::uint32_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | b[at + std::size_t(i)];
  return v;
}

std::uint32_t LittleEndian(const Bytes& b, std::size_t at, int n) {
  std::uint32_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = (v << 8) | b[at + std::size_t(i)];
  return v;
}

bool StartsWith(const Bytes& b, std::initializer_list<unsigned char> magic) {
  if (b.size() < magic.size()) return false;
  std::size_t i = 0;
  for (unsigned char m : magic)
    if (b[i++] != m) return false;
  return true;
}

std::optional<ImageHeaderSize> Png(const Bytes& b) {
  // Signature, then the IHDR chunk: length, "IHDR", width, height.
  if (b.size() < 24 || BigEndian(b, 12, 4) != 0x49484452u) return std::nullopt;
  return ImageHeaderSize{BigEndian(b, 16, 4), BigEndian(b, 20, 4), "PNG"};
}

std::optional<ImageHeaderSize> Bmp(const Bytes& b) {
  if (b.size() < 26) return std::nullopt;
  if (LittleEndian(b, 14, 4) == 12) {  // OS/2 BITMAPCOREHEADER: 16-bit sizes
    return ImageHeaderSize{LittleEndian(b, 18, 2), LittleEndian(b, 20, 2), "BMP"};
  }
  // Height is negative for top-down bitmaps.
  const auto width = std::int32_t(LittleEndian(b, 18, 4));
  const auto height = std::int32_t(LittleEndian(b, 22, 4));
  return ImageHeaderSize{width, height < 0 ? -(long long)height : height, "BMP"};
}

// Walks the JPEG's segments to the first frame header (SOF0..SOF15 other
// than DHT, JPG and DAC).
std::optional<ImageHeaderSize> Jpeg(std::ifstream& in) {
  in.clear();
  in.seekg(2);
  for (int segment = 0; segment < 1000; ++segment) {
    int c = in.get();
    if (c != 0xFF) return std::nullopt;
    while (c == 0xFF) c = in.get();  // fill bytes
    if (c == EOF) return std::nullopt;
    if (c == 0x01 || (c >= 0xD0 && c <= 0xD7)) continue;  // no length
    const Bytes len = ReadPrefix(in, 2);
    if (len.size() < 2 || BigEndian(len, 0, 2) < 2) return std::nullopt;
    const std::uint32_t n = BigEndian(len, 0, 2) - 2;
    const bool sof = c >= 0xC0 && c <= 0xCF && c != 0xC4 && c != 0xC8 && c != 0xCC;
    if (sof) {
      const Bytes f = ReadPrefix(in, 5);  // precision, height, width
      if (f.size() < 5) return std::nullopt;
      return ImageHeaderSize{BigEndian(f, 3, 2), BigEndian(f, 1, 2), "JPEG"};
    }
    in.seekg(n, std::ios::cur);
    if (!in) return std::nullopt;
  }
  return std::nullopt;
}

// First image file directory: tags 256 (ImageWidth) and 257 (ImageLength).
std::optional<ImageHeaderSize> Tiff(std::ifstream& in, bool little) {
  const auto read = [&](std::streamoff at, int n) -> std::optional<std::uint32_t> {
    in.clear();
    in.seekg(at);
    const Bytes b = ReadPrefix(in, std::size_t(n));
    if (int(b.size()) < n) return std::nullopt;
    return little ? LittleEndian(b, 0, n) : BigEndian(b, 0, n);
  };
  const auto ifd = read(4, 4);
  if (!ifd) return std::nullopt;
  const auto count = read(*ifd, 2);
  if (!count) return std::nullopt;
  long long width = -1, height = -1;
  for (std::uint32_t i = 0; i < *count && i < 4096; ++i) {
    const std::streamoff entry = std::streamoff(*ifd) + 2 + 12 * std::streamoff(i);
    const auto tag = read(entry, 2), type = read(entry + 2, 2);
    if (!tag || !type) return std::nullopt;
    if (*tag != 256 && *tag != 257) continue;
    const auto value = read(entry + 8, *type == 3 ? 2 : 4);  // SHORT or LONG
    if (!value) return std::nullopt;
    (*tag == 256 ? width : height) = *value;
  }
  if (width < 0 || height < 0) return std::nullopt;
  return ImageHeaderSize{width, height, "TIFF"};
}

// "P5 640 480 255", with # comments between the tokens.
std::optional<ImageHeaderSize> Pnm(const Bytes& b) {
  std::size_t i = 2;
  std::array<long long, 2> size{};
  for (long long& v : size) {
    while (i < b.size() && (std::isspace(b[i]) || b[i] == '#')) {
      if (b[i] == '#')
        while (i < b.size() && b[i] != '\n') ++i;
      else
        ++i;
    }
    if (i >= b.size() || !std::isdigit(b[i])) return std::nullopt;
    v = 0;
    for (; i < b.size() && std::isdigit(b[i]); ++i) {
      v = v * 10 + (b[i] - '0');
      if (v > (1LL << 40)) return std::nullopt;
    }
  }
  return ImageHeaderSize{size[0], size[1], "PNM"};
}

std::optional<ImageHeaderSize> WebP(const Bytes& b) {
  if (b.size() < 30) return std::nullopt;
  const std::uint32_t chunk = BigEndian(b, 12, 4);
  if (chunk == 0x56503820u) {  // "VP8 ": 14-bit sizes after the start code
    return ImageHeaderSize{LittleEndian(b, 26, 2) & 0x3FFF, LittleEndian(b, 28, 2) & 0x3FFF, "WebP"};
  }
  if (chunk == 0x5650384Cu) {  // "VP8L": 14-bit width-1, height-1
    const std::uint32_t bits = LittleEndian(b, 21, 4);
    return ImageHeaderSize{(bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1, "WebP"};
  }
  if (chunk == 0x56503858u) {  // "VP8X": 24-bit canvas width-1, height-1
    return ImageHeaderSize{LittleEndian(b, 24, 3) + 1, LittleEndian(b, 27, 3) + 1, "WebP"};
  }
  return std::nullopt;
}

}  // namespace

std::optional<ImageHeaderSize> ReadImageHeaderSize(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  const Bytes b = ReadPrefix(in, 64);
  if (StartsWith(b, {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'})) return Png(b);
  if (StartsWith(b, {0xFF, 0xD8})) return Jpeg(in);
  if (StartsWith(b, {'B', 'M'})) return Bmp(b);
  if (StartsWith(b, {'I', 'I', 42, 0})) return Tiff(in, true);
  if (StartsWith(b, {'M', 'M', 0, 42})) return Tiff(in, false);
  if (b.size() >= 2 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6') return Pnm(b);
  if (StartsWith(b, {'R', 'I', 'F', 'F'}) && b.size() >= 12 && BigEndian(b, 8, 4) == 0x57454250u) {
    return WebP(b);
  }
  return std::nullopt;
}

std::string ImageSizeRefusal(long long width, long long height) {
  if (width <= 0 || height <= 0) {
    return "declares an empty image (" + std::to_string(width) + " x " + std::to_string(height) + ")";
  }
  if (width > kMaxImageSide || height > kMaxImageSide || width * height > kMaxImagePixels) {
    return std::to_string(width) + " x " + std::to_string(height) +
           " px exceeds calbench's image limit (" + std::to_string(kMaxImageSide) + " px per side, " +
           std::to_string(kMaxImagePixels / 1'000'000) + " megapixels); refused before decoding";
  }
  return {};
}

}  // namespace calbench
