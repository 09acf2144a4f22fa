#include "rigs/motion/robot.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "rigs/motion/digital_io.h"

namespace calbench::rigs {
namespace {

constexpr double kPi = std::numbers::pi;

// A UR5-like arm (standard DH, mm).
DhChain Ur5() {
  return {{{0, kPi / 2, 89.159, 0},
           {-425, 0, 0, 0},
           {-392.25, 0, 0, 0},
           {0, kPi / 2, 109.15, 0},
           {0, -kPi / 2, 94.65, 0},
           {0, 0, 82.3, 0}}};
}

TEST(DhKinematics, ZeroPoseMatchesHandComputedChain) {
  // q = 0: all rotations about z vanish. Composing RotX(alpha) and
  // translations by hand: x = a2 + a3 = -817.25, y = -(d4 + d6) = -191.45,
  // z = d1 - d5 = -5.491.
  const RigidTransform T = DhForwardKinematics(Ur5(), Joints::Zero());
  EXPECT_NEAR(T.translation().x(), -817.25, 1e-9);
  EXPECT_NEAR(T.translation().y(), -191.45, 1e-9);
  EXPECT_NEAR(T.translation().z(), 89.159 - 94.65, 1e-9);
}

TEST(DhKinematics, InverseRecoversForwardPoses) {
  Joints q;
  q << 0.3, -1.2, 1.1, -0.9, -1.4, 0.2;
  const RigidTransform T = DhForwardKinematics(Ur5(), q);
  Joints seed = q + Joints::Constant(0.1);
  const auto sol = DhInverseKinematics(Ur5(), T, seed);
  ASSERT_TRUE(sol);
  const TransformError e = CompareTransforms(DhForwardKinematics(Ur5(), *sol), T);
  EXPECT_LT(e.translation_mm, 1e-6);
  EXPECT_LT(e.rotation_rad, 1e-8);
}

SimRobotConfig TestRobot() {
  SimRobotConfig c;
  c.dh = Ur5();
  c.start << 0, -1.5, 1.5, -1.5, -1.5, 0;
  c.seed = 3;
  return c;
}

TEST(SimRobot, RepeatabilityStaysWithinBallButIsNotZero) {
  auto clock = std::make_shared<SimClock>();
  SimRobot robot("arm", TestRobot(), clock);
  robot.configure();
  robot.activate();
  Joints a = TestRobot().start, b = a;
  b[0] += 0.5;
  const RigidTransform nominal = robot.forward_kinematics(b);
  double max_err = 0, min_err = 1;
  for (int i = 0; i < 200; ++i) {
    robot.move_joints(a);
    robot.move_joints(b);
    const double e = (robot.true_T_base_wrist().translation() - nominal.translation()).norm();
    max_err = std::max(max_err, e);
    min_err = std::min(min_err, e);
  }
  EXPECT_LE(max_err, 0.05);
  EXPECT_GT(max_err, 0.03);  // the ball is actually used
  // 399 moves of 0.5 rad at 1 rad/s (the first move, to the start, is empty).
  EXPECT_NEAR(clock->now_s(), 399 * 0.5, 1e-6);
}

TEST(SimRobot, JointOffsetErrorsAndEncoderNoiseShowInTruthAndReadings) {
  SimRobotConfig c = TestRobot();
  c.repeatability = 0;
  c.joint_offset_error[1] = 0.001;  // 1 mrad at the shoulder
  c.encoder_noise = 1e-4;
  SimRobot robot("arm", c, std::make_shared<SimClock>());
  robot.configure();
  robot.activate();
  robot.move_cartesian(robot.forward_kinematics(c.start));
  // Shoulder error x (upper arm + forearm reach) ~ 1e-3 rad x ~0.5-0.8 m.
  const double err =
      (robot.true_T_base_wrist().translation() - robot.forward_kinematics(c.start).translation()).norm();
  EXPECT_GT(err, 0.3);
  EXPECT_LT(err, 1.0);
  const Joints r1 = robot.joint_positions(), r2 = robot.joint_positions();
  EXPECT_NE(r1, r2);
  EXPECT_LT((r1 - c.start).cwiseAbs().maxCoeff(), 6e-4);
}

TEST(SimRobot, RefusesJointLimitAndInactiveMovesNamingDevice) {
  SimRobot robot("arm", TestRobot(), std::make_shared<SimClock>());
  EXPECT_THROW(robot.move_joints(Joints::Zero()), DeviceError);
  robot.configure();
  robot.activate();
  Joints q = Joints::Zero();
  q[2] = 4;
  try {
    robot.move_joints(q);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("arm: joint 3 target 4 rad outside"));
  }
}

TEST(SimDigitalLine, TriggerPulseAndInputDirection) {
  SimClock clock;
  SimDigitalLine trigger("cam_trigger", DigitalLine::Direction::output);
  SimDigitalLine pedal("pedal", DigitalLine::Direction::input);
  for (Device* d : {static_cast<Device*>(&trigger), static_cast<Device*>(&pedal)}) {
    d->configure();
    d->activate();
  }
  trigger.pulse(clock, Nanos{10'000});
  EXPECT_EQ(trigger.rising_edges(), 1);
  EXPECT_FALSE(trigger.read());
  EXPECT_EQ(clock.now(), Nanos{10'000});
  EXPECT_THROW(pedal.write(true), DeviceError);
  pedal.set_input(true);
  EXPECT_TRUE(pedal.read());
}

}  // namespace
}  // namespace calbench::rigs
