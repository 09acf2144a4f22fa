// Image dimensions from a file's header alone, so that a file claiming an
// absurd size (a decompression bomb: a few hundred kB of PNG that decodes
// to gigabytes) is refused before any decoder allocates for it. OpenCV 4.6
// has no header-only query, hence this small reader.
#pragma once

#include <optional>
#include <string>

namespace calbench {

struct ImageHeaderSize {
  long long width = 0;
  long long height = 0;
  std::string format;  // "PNG", "JPEG", "BMP", "TIFF", "PNM", "WebP"
};

// The size a file's header declares, for PNG, JPEG (baseline, progressive,
// lossless SOF markers), BMP, TIFF (first image), PNM (P1-P6) and WebP
// (VP8, VP8L, VP8X). Reads at most the header (a JPEG's segments up to its
// frame header). nullopt if the file cannot be opened, is of another format
// or its header is truncated; the caller then refuses the file.
std::optional<ImageHeaderSize> ReadImageHeaderSize(const std::string& path);

// The largest image calbench decodes: 16384 px per side and 100 megapixels
// (past any calibration camera's sensor; a 20000 x 20000 header is refused).
inline constexpr long long kMaxImageSide = 16384;
inline constexpr long long kMaxImagePixels = 100'000'000;

// Why an image of this size is refused, or empty if it is acceptable.
std::string ImageSizeRefusal(long long width, long long height);

}  // namespace calbench
