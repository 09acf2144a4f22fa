#include "libcal/mirror/board_labelling.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "libcal/camera/opencv_api.h"

namespace calbench {
namespace {

// Rotation about the board centre c: x -> R (x - c) + c.
RigidTransform AboutCentre(const Eigen::Matrix3d& R, const Eigen::Vector3d& c) {
  return {R, c - R * c};
}

// The permutation g induces: for each physical corner, the grid index of
// g(B_k). Throws if g does not map the grid onto itself (a logic error).
std::vector<int> InducedPermutation(const ChessboardGrid& grid, const RigidTransform& g) {
  std::vector<int> perm(std::size_t(grid.size()));
  const auto points = grid.ObjectPoints();
  for (std::size_t k = 0; k < points.size(); ++k) {
    const Eigen::Vector3d p = g * points[k];
    const int c = int(std::lround(p.x() / grid.square_mm));
    const int r = int(std::lround(p.y() / grid.square_mm));
    if (c < 0 || c >= grid.cols || r < 0 || r >= grid.rows) {
      throw std::logic_error("grid symmetry does not map the grid onto itself");
    }
    perm[k] = r * grid.cols + c;
  }
  return perm;
}

GridSymmetry MakeSymmetry(const ChessboardGrid& grid, const Eigen::Matrix3d& R,
                          std::string name) {
  const RigidTransform g = AboutCentre(R, grid.Centre());
  return {g, InducedPermutation(grid, g), std::move(name)};
}

Eigen::Matrix3d RotZ(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// Normalised image coordinates (x/z, y/z) of pixels, through the lens model.
std::vector<Eigen::Vector2d> Normalized(const LensModel& lens,
                                        std::span<const Eigen::Vector2d> pixels) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(pixels.size());
  for (const Eigen::Vector3d& v : lens.Unproject(pixels)) out.push_back(v.head<2>() / v.z());
  return out;
}

}  // namespace

std::vector<Eigen::Vector3d> ChessboardGrid::ObjectPoints() const {
  std::vector<Eigen::Vector3d> points;
  points.reserve(std::size_t(size()));
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) points.emplace_back(c * square_mm, r * square_mm, 0.0);
  return points;
}

Eigen::Vector3d ChessboardGrid::Centre() const {
  return {0.5 * (cols - 1) * square_mm, 0.5 * (rows - 1) * square_mm, 0.0};
}

GridSymmetry FlipSymmetry(const ChessboardGrid& grid) {
  return MakeSymmetry(grid, Eigen::Vector3d(-1, 1, -1).asDiagonal().toDenseMatrix(), "flip");
}

std::vector<GridSymmetry> InPlaneSymmetries(const ChessboardGrid& grid) {
  const double quarter = std::numbers::pi / 2;
  std::vector<GridSymmetry> out{MakeSymmetry(grid, Eigen::Matrix3d::Identity(), "identity")};
  if (grid.cols == grid.rows) out.push_back(MakeSymmetry(grid, RotZ(quarter), "rotate 90"));
  out.push_back(MakeSymmetry(grid, RotZ(2 * quarter), "rotate 180"));
  if (grid.cols == grid.rows) out.push_back(MakeSymmetry(grid, RotZ(3 * quarter), "rotate 270"));
  return out;
}

std::vector<Eigen::Vector2d> Relabel(std::span<const Eigen::Vector2d> corners,
                                     const GridSymmetry& symmetry) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(symmetry.permutation.size());
  for (int index : symmetry.permutation) out.push_back(corners[std::size_t(index)]);
  return out;
}

std::optional<RigidTransform> EstimateBoardPose(const LensModel& lens, const ChessboardGrid& grid,
                                                std::span<const Eigen::Vector2d> corners_px) {
  if (int(corners_px.size()) != grid.size()) return std::nullopt;
  const auto object = grid.ObjectPoints();
  return SolvePnPNormalized(object, Normalized(lens, corners_px));
}

double BoardReprojectionRms(const LensModel& lens, const ChessboardGrid& grid,
                            const RigidTransform& T_camera_board,
                            std::span<const Eigen::Vector2d> corners_px) {
  const auto object = grid.ObjectPoints();
  double sum = 0;
  for (std::size_t k = 0; k < object.size(); ++k) {
    sum += (lens.Project(T_camera_board * object[k]) - corners_px[k]).squaredNorm();
  }
  return std::sqrt(sum / double(object.size()));
}

std::optional<LabelledBoard> LabelBoardSide(const LensModel& lens, const ChessboardGrid& grid,
                                            std::span<const Eigen::Vector2d> corners_px,
                                            BoardFacing facing) {
  const auto pose = EstimateBoardPose(lens, grid, corners_px);
  if (!pose) return std::nullopt;
  LabelledBoard board{{corners_px.begin(), corners_px.end()}, *pose, 0};
  board.rms_px = BoardReprojectionRms(lens, grid, *pose, corners_px);
  // z away from the camera <=> the printed face is seen directly.
  const bool z_away = pose->rotation().col(2).dot(pose->translation()) > 0;
  const bool want_away = facing == BoardFacing::kDirect;
  if (z_away != want_away) board = ApplySymmetry(board, FlipSymmetry(grid));
  return board;
}

LabelledBoard ApplySymmetry(const LabelledBoard& board, const GridSymmetry& symmetry) {
  return {Relabel(board.corners_px, symmetry), board.T_camera_board * symmetry.g, board.rms_px};
}

LabelledBoard CanonicalDirectBoard(const ChessboardGrid& grid, const LabelledBoard& board) {
  // R(0,0) is the camera-x component of the board x axis; the half turn
  // negates it, so exactly one of the two labellings passes.
  if (board.T_camera_board.rotation()(0, 0) >= 0) return board;
  return ApplySymmetry(board, MakeSymmetry(grid, RotZ(std::numbers::pi), "rotate 180"));
}

}  // namespace calbench
