// Conversions from fixture descriptions (libcal/io) to the renderer's
// target patterns (rigs/camera).
#pragma once

#include "libcal/io/fixtures.h"
#include "rigs/camera/scene.h"

namespace calbench::session {

TargetPattern ToPattern(const Target& target);

}  // namespace calbench::session
