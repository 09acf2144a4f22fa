// Counter-based pseudo-random numbers: the value for (seed, stream, index)
// does not depend on what was drawn before, so a resumed run reproduces the
// noise of an uninterrupted one for the same sample -- provided the index
// (and stream) name what the draw belongs to (a protocol step, a sample),
// never a count of earlier draws in this process (a resumed process starts
// counting from zero and replays moves).
#pragma once

#include <cstdint>

namespace calbench::rigs {

// SplitMix64 finaliser: a bijective 64-bit mix.
uint64_t Mix64(uint64_t x);
// Uniform in (0, 1).
double HashUniform(uint64_t seed, uint64_t stream, uint64_t index);
// Standard normal (Box-Muller over two hashed uniforms).
double HashGaussian(uint64_t seed, uint64_t stream, uint64_t index);
// A stream of its own for each key within `stream` (e.g. one per move).
uint64_t KeyedStream(uint64_t stream, uint64_t key);

}  // namespace calbench::rigs
