// A plain 8-bit greyscale image: the one image type libcal passes around, so
// that no public header depends on a third-party image library.
#pragma once

#include <cstdint>
#include <vector>

namespace calbench {

struct ImageU8 {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  // row-major, width * height

  ImageU8() = default;
  ImageU8(int w, int h, std::uint8_t fill = 0)
      : width(w), height(h), pixels(std::size_t(w) * std::size_t(h), fill) {}
  std::uint8_t& at(int x, int y) { return pixels[std::size_t(y) * std::size_t(width) + std::size_t(x)]; }
  std::uint8_t at(int x, int y) const {
    return pixels[std::size_t(y) * std::size_t(width) + std::size_t(x)];
  }
  bool empty() const { return pixels.empty(); }
};

}  // namespace calbench
