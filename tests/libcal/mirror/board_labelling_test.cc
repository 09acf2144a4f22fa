#include "libcal/mirror/board_labelling.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "libcal/mirror/mirror_optics.h"
#include "tests/libcal/mirror/test_rig.h"

namespace calbench {
namespace {

using test::Deg;

TEST(GridSymmetries, CountAndPermuteTheGrid) {
  const ChessboardGrid rect{5, 7, 5}, square{4, 4, 10};
  EXPECT_EQ(InPlaneSymmetries(rect).size(), 2u);
  EXPECT_EQ(InPlaneSymmetries(square).size(), 4u);
  for (const auto& s : InPlaneSymmetries(square)) {
    std::vector<int> sorted = s.permutation;
    std::sort(sorted.begin(), sorted.end());
    for (int k = 0; k < square.size(); ++k) EXPECT_EQ(sorted[std::size_t(k)], k);
  }
  // 180 degrees on 5x7: corner 0 <-> the last corner.
  EXPECT_EQ(InPlaneSymmetries(rect)[1].permutation.front(), rect.size() - 1);
  // The flip swaps columns and keeps rows: corner (0, 0) <-> (cols-1, 0).
  EXPECT_EQ(FlipSymmetry(rect).permutation.front(), rect.cols - 1);
  EXPECT_NEAR(FlipSymmetry(rect).g.rotation().determinant(), 1.0, 1e-12);
}

std::vector<Eigen::Vector2d> Project(const LensModel& lens, const ChessboardGrid& grid,
                                     const RigidTransform& T) {
  std::vector<Eigen::Vector2d> px;
  for (const auto& p : grid.ObjectPoints()) px.push_back(lens.Project(T * p));
  return px;
}

TEST(LabelBoardSide, UndoesAFlippedDetectorOrderForADirectBoard) {
  const LensModel lens = NeedlePaperCamera();
  const ChessboardGrid grid{5, 7, 5};
  const RigidTransform truth(Eigen::AngleAxisd(Deg(20), Eigen::Vector3d(1, 1, 0).normalized())
                                 .toRotationMatrix(),
                             {-10, -15, 140});
  const auto physical = Project(lens, grid, truth);
  const auto flipped = test::ScrambleAs(physical, FlipSymmetry(grid));
  const auto board = LabelBoardSide(lens, grid, flipped, BoardFacing::kDirect);
  ASSERT_TRUE(board);
  const LabelledBoard canonical = CanonicalDirectBoard(grid, *board);
  EXPECT_LT(CompareTransforms(canonical.T_camera_board, truth).translation_mm, 1e-4);
  for (std::size_t k = 0; k < physical.size(); ++k) {
    EXPECT_LT((canonical.corners_px[k] - physical[k]).norm(), 1e-9);
  }
  // The 180-degree labelling is mapped to the same canonical one.
  const auto turned = test::ScrambleAs(physical, InPlaneSymmetries(grid)[1]);
  const auto board2 = LabelBoardSide(lens, grid, turned, BoardFacing::kDirect);
  ASSERT_TRUE(board2);
  EXPECT_LT(CompareTransforms(CanonicalDirectBoard(grid, *board2).T_camera_board, truth)
                .translation_mm,
            1e-4);
}

TEST(LabelBoardSide, GivesAMirroredBoardThePoseFacingTheCamera) {
  const LensModel lens = NeedlePaperCamera();
  const ChessboardGrid grid{4, 4, 10};
  const RigidTransform truth = test::TrueTransducerBoardPose(grid);
  const Plane mirror{Eigen::Vector3d(0.1, 0.2, 1).normalized(), 150};
  std::vector<Eigen::Vector2d> physical;
  for (const auto& p : grid.ObjectPoints()) {
    physical.push_back(lens.Project(ReflectPoint(mirror, truth * p)));
  }
  for (const GridSymmetry& s : {FlipSymmetry(grid), InPlaneSymmetries(grid)[0]}) {
    const auto board =
        LabelBoardSide(lens, grid, test::ScrambleAs(physical, s), BoardFacing::kMirrored);
    ASSERT_TRUE(board);
    const RigidTransform& T = board->T_camera_board;
    EXPECT_LT(T.rotation().col(2).dot(T.translation()), 0) << s.name;
    EXPECT_LT(board->rms_px, 1e-6);
  }
}

}  // namespace
}  // namespace calbench
