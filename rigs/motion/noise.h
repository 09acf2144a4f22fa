// Counter-based pseudo-random numbers: the value for (seed, stream, index)
// does not depend on what was drawn before, so a resumed run reproduces the
// noise of an uninterrupted one for the same sample -- provided the index
// (and stream) name what the draw belongs to (a protocol step, a sample),
// never a count of earlier draws in this process (a resumed process starts
// counting from zero and replays moves).
#pragma once

#include <cmath>
#include <cstdint>
#include <utility>

namespace calbench::rigs {

// SplitMix64 finaliser: a bijective 64-bit mix.
uint64_t Mix64(uint64_t x);
// Uniform in (0, 1).
double HashUniform(uint64_t seed, uint64_t stream, uint64_t index);
// Standard normal (Box-Muller over two hashed uniforms).
double HashGaussian(uint64_t seed, uint64_t stream, uint64_t index);
// A stream of its own for each key within `stream` (e.g. one per move).
uint64_t KeyedStream(uint64_t stream, uint64_t key);

// A SplitMix64 sequence started from a hashed key: one Mix64 a uniform, so
// a twin's per-frame noise and per-cell scatterers cost a few ns a number
// (HashUniform / HashGaussian hash every draw from scratch, and Box-Muller
// costs a log and a cos per value). Keyed like the functions above: the key
// names what the sequence belongs to (seed ^ KeyedStream(stream, frame)).
class SplitMix {
 public:
  explicit SplitMix(std::uint64_t key) : state_(Mix64(key)) {}
  double Uniform() {  // [0, 1)
    state_ += 0x9e3779b97f4a7c15ULL;
    return double(Mix64(state_) >> 11) * 0x1.0p-53;
  }
  // Two independent standard normals (Marsaglia's polar method).
  std::pair<double, double> GaussianPair() {
    double x, y, r2;
    do {
      x = 2 * Uniform() - 1;
      y = 2 * Uniform() - 1;
      r2 = x * x + y * y;
    } while (r2 >= 1 || r2 == 0);
    const double scale = std::sqrt(-2 * std::log(r2) / r2);
    return {x * scale, y * scale};
  }

 private:
  std::uint64_t state_;
};

}  // namespace calbench::rigs
