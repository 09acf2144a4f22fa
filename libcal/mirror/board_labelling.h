// Chessboard corner labelling: from the corner order a detector returns to
// physical corner ids, for boards seen directly or in a mirror.
//
// A detector reports a grid of corners but cannot know which physical
// corner is which when the board is symmetric: a 5x7-corner board maps onto
// itself under a 180 degree turn, a square 4x4 one under every 90 degree
// turn, and any board under a flip (seen "from behind"). Every such
// relabelling is a rigid motion g of the board frame mapping the grid onto
// itself, so the pose of a relabelled board is simply T * g: one PnP per
// board is enough to enumerate all candidates.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"

namespace calbench {

// A chessboard by its inner corners: cols corners per row (OpenCV's
// patternSize.width), rows rows, square pitch in mm. Corner id r*cols + c
// sits at (c * square, r * square, 0) in the board frame (OpenCV order).
struct ChessboardGrid {
  int cols = 0;
  int rows = 0;
  double square_mm = 0;

  int size() const { return cols * rows; }
  std::vector<Eigen::Vector3d> ObjectPoints() const;
  Eigen::Vector3d Centre() const;
};

// A relabelling: the board-frame motion g and the permutation it induces,
// physical id k <- detected index permutation[k] (the corner at g(B_k)).
struct GridSymmetry {
  RigidTransform g;
  std::vector<int> permutation;
  std::string name;  // "identity", "rotate 90", ..., "flip"
};

// The turn by 180 degrees about the board's y axis through its centre:
// swaps the side the board is seen from.
GridSymmetry FlipSymmetry(const ChessboardGrid& grid);
// In-plane turns about the board centre that map the grid onto itself:
// {0, 180} for rectangular grids, {0, 90, 180, 270} for square ones.
// The identity comes first.
std::vector<GridSymmetry> InPlaneSymmetries(const ChessboardGrid& grid);

// corners relabelled by a symmetry: out[k] = corners[permutation[k]].
std::vector<Eigen::Vector2d> Relabel(std::span<const Eigen::Vector2d> corners,
                                     const GridSymmetry& symmetry);

// Which side of the printed board the camera looks at. kDirect: the board
// itself (its z axis points away from the camera). kMirrored: its mirror
// image, labelled with physical ids; the proper pose PnP then finds for
// the image has its z axis pointing towards the camera.
enum class BoardFacing { kDirect, kMirrored };

// Corners labelled by physical id and the pose PnP fits to them (for
// kMirrored, the pose of the virtual board, see UnmirrorPose).
struct LabelledBoard {
  std::vector<Eigen::Vector2d> corners_px;
  RigidTransform T_camera_board;
  double rms_px = 0;  // reprojection RMS of the PnP fit
};

// PnP (through the lens model) of the corners in detector order.
// nullopt if the counts differ from the grid or PnP fails.
std::optional<RigidTransform> EstimateBoardPose(const LensModel& lens, const ChessboardGrid& grid,
                                                std::span<const Eigen::Vector2d> corners_px);

// Reprojection RMS (px) of board corners at a pose.
double BoardReprojectionRms(const LensModel& lens, const ChessboardGrid& grid,
                            const RigidTransform& T_camera_board,
                            std::span<const Eigen::Vector2d> corners_px);

// PnP, then the flip if the fitted pose shows the wrong side for `facing`.
// The remaining in-plane ambiguity is left to the caller.
std::optional<LabelledBoard> LabelBoardSide(const LensModel& lens, const ChessboardGrid& grid,
                                            std::span<const Eigen::Vector2d> corners_px,
                                            BoardFacing facing);

// Applies a symmetry to a labelled board: relabelled corners, pose T * g.
LabelledBoard ApplySymmetry(const LabelledBoard& board, const GridSymmetry& symmetry);

// The mirror board's 180 degree ambiguity does not change the mirror plane,
// but fixing it makes per-image poses comparable: choose the labelling
// whose board x axis points most towards the camera's +x.
LabelledBoard CanonicalDirectBoard(const ChessboardGrid& grid, const LabelledBoard& board);

}  // namespace calbench
