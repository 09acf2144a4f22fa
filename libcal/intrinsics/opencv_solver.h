// The comparison solver: OpenCV's calibrateCamera (Zhang's closed-form
// seed + Levenberg-Marquardt), on the same problem as the mrcal solver.
// No outlier rejection, no board warp, no covariance (the uncertainty
// functions refuse its solutions).
#pragma once

#include <optional>
#include <string>

#include "libcal/intrinsics/intrinsics_problem.h"

namespace calbench {

// options.lensmodel must be LENSMODEL_OPENCV4, 5 or 8 (OpenCV's 4-, 5- and
// 8-coefficient models, same parameter order as mrcal's). Only the corners
// with weight > 0 are used; weights are otherwise ignored (OpenCV has no
// per-point weights). Throws IntrinsicsError.
// Why SolveIntrinsicsOpenCv cannot solve for a lens model, or nullopt if
// it can: callers check it before any work.
std::optional<std::string> WhyOpenCvCannotSolve(const std::string& lensmodel);

IntrinsicsSolution SolveIntrinsicsOpenCv(const IntrinsicsProblem& problem,
                                         const IntrinsicsOptions& options);

}  // namespace calbench
