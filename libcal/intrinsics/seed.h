// Seeding of the intrinsics solve, as mrcal does it (mrcal.seed_stereographic
// in mrcal 2.2): a focal-length estimate, a stereographic core centred on
// the imager, and per-view PnP poses from corners unprojected through it.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>
#include <vector>

#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"
#include "libcal/intrinsics/intrinsics_problem.h"

namespace calbench {

// Focal length (px) from homographies with the principal point fixed at the
// imager centre and square pixels: Zhang's orthogonality and equal-norm
// constraints on the first two rotation columns, solved for 1/f^2 by least
// squares over all views. nullopt if the views do not constrain f (all
// fronto-parallel, or 1/f^2 comes out non-positive).
std::optional<double> FocalFromHomographies(std::span<const Eigen::Matrix3d> homographies,
                                            ImagerSize imager);

// Focal estimate from the problem's views (FocalFromHomographies), or
// options.focal_seed_px if given. Throws IntrinsicsError if unobservable.
double SeedFocal(const IntrinsicsProblem& problem, std::span<const int> views,
                 const IntrinsicsOptions& options);

// Poses of the target in each view from its corners unprojected through
// seed_model, by PnP. Throws IntrinsicsError naming a view whose PnP fails.
std::vector<RigidTransform> SeedPoses(const IntrinsicsProblem& problem, std::span<const int> views,
                                      const LensModel& seed_model);

// Largest angle (deg) between a view's target normal and the mean normal:
// near 0 means all views are parallel, and focal length and distance are
// then not separable.
double TiltSpreadDeg(std::span<const RigidTransform> T_camera_target);

}  // namespace calbench
