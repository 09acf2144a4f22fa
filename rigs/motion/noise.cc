#include "rigs/motion/noise.h"

#include <cmath>
#include <numbers>

namespace calbench::rigs {

uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

double HashUniform(uint64_t seed, uint64_t stream, uint64_t index) {
  const uint64_t h = Mix64(Mix64(Mix64(seed) ^ stream) ^ index);
  return (static_cast<double>(h >> 11) + 0.5) * 0x1.0p-53;  // never 0 or 1
}

double HashGaussian(uint64_t seed, uint64_t stream, uint64_t index) {
  const double u1 = HashUniform(seed, stream, 2 * index);
  const double u2 = HashUniform(seed, stream, 2 * index + 1);
  return std::sqrt(-2 * std::log(u1)) * std::cos(2 * std::numbers::pi * u2);
}

uint64_t KeyedStream(uint64_t stream, uint64_t key) { return Mix64(Mix64(key) ^ stream); }

}  // namespace calbench::rigs
