#include "libcal/mirror/closed_form.h"

#include <gtest/gtest.h>

#include "libcal/mirror/simulation.h"
#include "tests/libcal/mirror/test_rig.h"

namespace calbench {
namespace {

using test::Deg;

class ClosedFormTest : public ::testing::Test {
 protected:
  void SetUp() override {
    poses_ = GenerateMirrorPoses(setup_.lens, rig_, {.num_poses = 10, .seed = 3});
  }
  RawMirrorView Exact(std::size_t i) const {
    return ProjectMirrorView(setup_.lens, rig_, poses_[i], SlabModel::kRefraction,
                             "image " + std::to_string(i));
  }
  // Image 0 with the transducer corners in the order a detector starting at
  // another corner reports them (in-plane symmetry r).
  RawMirrorView Scrambled(std::size_t r) const {
    RawMirrorView raw = Exact(0);
    raw.transducer_board_px =
        test::ScrambleAs(*raw.transducer_board_px, InPlaneSymmetries(rig_.transducer_board)[r]);
    return raw;
  }
  MirrorRig rig_ = test::StandardRig();
  MirrorSetup setup_ = test::SetupFor(rig_);
  std::vector<RigidTransform> poses_;
};

TEST_F(ClosedFormTest, RecoversTheBoardPerImageOnExactData) {
  std::vector<MirrorView> views;
  for (std::size_t i = 0; i < poses_.size(); ++i) {
    const ViewOutcome out = PrepareView(setup_, Exact(i));
    ASSERT_TRUE(out.view) << out.message;
    // delta(theta) is taken at the board centre, exact only there: the
    // corners' depths differ by a few microns, which the 30 mm board turns
    // into a few hundredths of a degree. The refinement removes it.
    const TransformError e =
        CompareTransforms(out.view->T_camera_transducerboard, rig_.T_camera_transducerboard);
    EXPECT_LT(e.translation_mm, 0.1) << i;
    EXPECT_LT(e.rotation_rad, Deg(0.05)) << i;
    views.push_back(*out.view);
  }
  const TransformError e = CompareTransforms(CombineViews(views), rig_.T_camera_transducerboard);
  EXPECT_LT(e.translation_mm, 0.1);
}

TEST_F(ClosedFormTest, CorrectsARotatedTransducerLabellingWithThePrior) {
  for (std::size_t r = 1; r < 4; ++r) {
    const ViewOutcome out = PrepareView(setup_, Scrambled(r));
    ASSERT_TRUE(out.view) << out.message;
    EXPECT_NE(out.view->labelling, "identity");
    EXPECT_LT(CompareTransforms(out.view->T_camera_transducerboard, rig_.T_camera_transducerboard)
                  .translation_mm,
              0.1);
  }
}

TEST_F(ClosedFormTest, RefusesALabellingThePriorCannotResolve) {
  // A prior turned 45 deg about the board normal sits between two labellings.
  MirrorSetup setup = setup_;
  const RigidTransform turn(
      Eigen::AngleAxisd(Deg(45), Eigen::Vector3d::UnitZ()).toRotationMatrix(),
      rig_.transducer_board.Centre() -
          Eigen::AngleAxisd(Deg(45), Eigen::Vector3d::UnitZ()) * rig_.transducer_board.Centre());
  setup.prior = BoardPriorFromPose(rig_.T_camera_transducerboard * turn, Deg(30));
  const ViewOutcome out = PrepareView(setup, Exact(0));
  EXPECT_FALSE(out.view);
  EXPECT_NE(out.message.find("labelling prior"), std::string::npos) << out.message;

  setup.prior.reset();
  const ViewOutcome none = PrepareView(setup, Exact(0));
  EXPECT_FALSE(none.view);
  EXPECT_NE(none.message.find("symmetric"), std::string::npos) << none.message;
}

// Issue 9: the prior can be given as a direction (cal-mirror --board-prior):
// the board's x axis in the camera frame, here only roughly right (25 deg
// off the true axis, out of the board plane too), picks the true labelling
// from every detector order, and reports how far from the prior it was.
TEST_F(ClosedFormTest, ResolvesTheLabellingFromAnApproximateXAxisDirection) {
  const Eigen::Vector3d x_true = rig_.T_camera_transducerboard.rotation().col(0);
  const Eigen::Vector3d tilt_axis = x_true.cross(Eigen::Vector3d(0.3, -0.5, 0.8)).normalized();
  MirrorSetup setup = setup_;
  setup.prior = BoardPrior{Eigen::AngleAxisd(Deg(25), tilt_axis) * x_true * 3.0, Deg(30)};
  for (std::size_t r = 0; r < 4; ++r) {
    const ViewOutcome out = PrepareView(setup, Scrambled(r));
    ASSERT_TRUE(out.view) << out.message;
    EXPECT_NEAR(out.view->prior_angle_rad, Deg(25), Deg(0.5));
    EXPECT_LT(CompareTransforms(out.view->T_camera_transducerboard, rig_.T_camera_transducerboard)
                  .translation_mm,
              0.1);
  }
}

TEST_F(ClosedFormTest, RefusesMissingBoardsWithTheImageName) {
  RawMirrorView no_mirror = Exact(0);
  no_mirror.mirror_board_px.reset();
  EXPECT_EQ(PrepareView(setup_, no_mirror).message, "image 0: mirror board not found");
  RawMirrorView no_board = Exact(1);
  no_board.transducer_board_px.reset();
  EXPECT_EQ(PrepareView(setup_, no_board).message,
            "image 1: transducer board not found in the mirror");
}

TEST_F(ClosedFormTest, RefusesAMirrorNearlyParallelToTheImagePlane) {
  // Turn the mirror of pose 0 so that its normal is 2 deg off the axis.
  const Eigen::Vector3d z = -Eigen::Vector3d(0.02, 0.0, 1).normalized();
  Eigen::Matrix3d R;
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitX().dot(z) * z;
  R << x.normalized(), z.cross(x.normalized()), z;
  const RigidTransform flat(R, Eigen::Vector3d(30, 0, 150));
  const ViewOutcome out = PrepareView(
      setup_, ProjectMirrorView(setup_.lens, rig_, flat, SlabModel::kRefraction, "flat"));
  EXPECT_FALSE(out.view);
  EXPECT_NE(out.message.find("nearly parallel"), std::string::npos) << out.message;
}

}  // namespace
}  // namespace calbench
