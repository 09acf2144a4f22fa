// Every OpenCV call in calbench goes through this file, so that an OpenCV
// upgrade (OpenCV 5) touches one place. Inputs and outputs are calbench and
// Eigen types; no OpenCV type appears in this header.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/camera/image.h"
#include "libcal/geometry/rigid_transform.h"

namespace calbench {

// An image file that cannot be read or written; the message names the file.
class ImageFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads any format OpenCV's imread reads, converted to 8-bit grey.
ImageU8 ReadImage(const std::string& path);
// Writes by extension (.png recommended: lossless).
void WriteImage(const std::string& path, const ImageU8& image);

// Inner corners of a chessboard with cols x rows inner corners, in OpenCV's
// order (row by row). Tries findChessboardCornersSB first (sub-pixel
// accurate by itself), then findChessboardCorners + cornerSubPix.
// nullopt if the board is not found.
std::optional<std::vector<Eigen::Vector2d>> FindChessboardCorners(const ImageU8& image,
                                                                  int cols, int rows);

// Pose of an object from points in the object frame and their observations
// as normalised image coordinates (x/z, y/z: already undistorted through
// the lens model), by OpenCV's iterative PnP (SQPnP seed for >= 3 points).
// Returns T_camera_object, or nullopt if the solver fails.
std::optional<RigidTransform> SolvePnPNormalized(std::span<const Eigen::Vector3d> points_object,
                                                 std::span<const Eigen::Vector2d> normalized);

// Laplacian variance, a cheap sharpness score (higher = sharper) used to
// reject blurred views at the bench.
double SharpnessScore(const ImageU8& image);

}  // namespace calbench
