// One behavioural test suite for every stepper-axis back-end. A back-end is
// a type with
//   static AxisRig Make(const StepperConfig&, const SimStageConfig&);
// that builds an axis whose steps drive a SimCarriage. Instantiated for the
// simulated twin (tests/rigs/motion) and for the libgpiod driver running over
// the libgpiod stand-in (tests/rigs/gpiod).
#pragma once

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>
#include <memory>

#include "rigs/motion/sim_stage.h"
#include "rigs/motion/stepper_axis.h"

namespace calbench::rigs::testing {

struct AxisRig {
  std::shared_ptr<SimClock> clock;
  std::unique_ptr<LinearAxis> axis;
  std::function<SimCarriage&()> carriage;  // ground truth
};

// 100 steps/mm, 100 mm travel, home switch at the min end.
inline StepperConfig TestCalibration() {
  StepperConfig c;
  c.steps_per_unit = 100;
  c.limits = {0.5, 99.5, 20, 200};
  c.settle_time_s = 0.05;
  c.homing.seek_speed = 10;
  c.homing.approach_speed = 0.5;
  return c;
}

inline SimStageConfig TestPhysics() {
  SimStageConfig p;
  p.steps_per_unit = 100;
  p.home_switch = 0;
  p.limit_min = -3;
  p.limit_max = 103;
  p.start_position = 40;
  return p;
}

template <class Backend>
class AxisConformance : public ::testing::Test {
 protected:
  AxisRig Make(StepperConfig c = TestCalibration(), SimStageConfig p = TestPhysics()) {
    AxisRig rig = Backend::Make(c, p);
    rig.axis->configure();
    rig.axis->activate();
    return rig;
  }
};
TYPED_TEST_SUITE_P(AxisConformance);

using ::testing::HasSubstr;

TYPED_TEST_P(AxisConformance, RefusesMotionUntilHomed) {
  AxisRig rig = this->Make();
  EXPECT_EQ(rig.axis->state(), AxisState::unhomed);
  try {
    rig.axis->move_absolute(10);
    FAIL() << "move before homing must throw";
  } catch (const DeviceError& e) {
    EXPECT_THAT(e.what(), HasSubstr("stage: cannot move: not homed"));
  }
  EXPECT_DOUBLE_EQ(rig.carriage().position(), 40);
}

TYPED_TEST_P(AxisConformance, HomingLatchesSwitchEdgeFromEitherSide) {
  for (double start : {40.0, -1.0}) {  // -1: starts on the home switch
    SimStageConfig p = TestPhysics();
    p.start_position = start;
    AxisRig rig = this->Make(TestCalibration(), p);
    rig.axis->home();
    EXPECT_EQ(rig.axis->state(), AxisState::idle);
    EXPECT_DOUBLE_EQ(rig.axis->position(), 0);
    // The edge is where the carriage first reaches x <= 0 moving down: within
    // one 10 um step of the switch.
    EXPECT_NEAR(rig.carriage().position(), 0, 0.01 + 1e-12) << "start " << start;
    EXPECT_LE(rig.carriage().position(), 0);
    EXPECT_TRUE(rig.carriage().inputs().home);
  }
}

TYPED_TEST_P(AxisConformance, MovesByOneStep) {
  AxisRig rig = this->Make();
  rig.axis->home();
  rig.axis->move_absolute(10);
  const double x0 = rig.carriage().position();
  EXPECT_NEAR(x0, 10, 0.011);
  rig.axis->move_relative(rig.axis->resolution());
  EXPECT_DOUBLE_EQ(rig.axis->position(), 10.01);
  EXPECT_NEAR(rig.carriage().position() - x0, 0.01, 1e-9);
  rig.axis->move_relative(-rig.axis->resolution());
  EXPECT_DOUBLE_EQ(rig.axis->position(), 10.0);
  EXPECT_NEAR(rig.carriage().position() - x0, 0, 1e-9);
}

TYPED_TEST_P(AxisConformance, RefusesTargetsOutsideSoftLimitsBeforeMoving) {
  AxisRig rig = this->Make();
  rig.axis->home();
  rig.axis->move_absolute(50);
  const double x = rig.carriage().position();
  for (double target : {99.6, 0.4, -20.0}) {
    try {
      rig.axis->move_absolute(target);
      FAIL() << target;
    } catch (const DeviceError& e) {
      EXPECT_THAT(e.what(), HasSubstr("stage: target"));
      EXPECT_THAT(e.what(), HasSubstr("outside soft limits [0.5, 99.5]"));
    }
    EXPECT_EQ(rig.carriage().position(), x);
    EXPECT_EQ(rig.axis->state(), AxisState::idle);
  }
  rig.axis->move_absolute(99.5);  // the limit itself is allowed
  EXPECT_DOUBLE_EQ(rig.axis->position(), 99.5);
}

TYPED_TEST_P(AxisConformance, LimitSwitchLatchesAlarmUntilResetAndRehomed) {
  SimStageConfig p = TestPhysics();
  p.limit_max = 80;  // switch inside the (mis-calibrated) soft range
  AxisRig rig = this->Make(TestCalibration(), p);
  rig.axis->home();
  EXPECT_THROW(
      {
        try {
          rig.axis->move_absolute(90);
        } catch (const DeviceError& e) {
          EXPECT_THAT(e.what(), HasSubstr("stage: alarm: max limit switch hit"));
          throw;
        }
      },
      DeviceError);
  EXPECT_EQ(rig.axis->state(), AxisState::alarm);
  EXPECT_NEAR(rig.carriage().position(), 80, 0.011);  // stopped at the switch
  EXPECT_THROW(rig.axis->move_absolute(10), DeviceError);
  EXPECT_THROW(rig.axis->home(), DeviceError);  // reset first
  rig.axis->reset_alarm();
  EXPECT_EQ(rig.axis->state(), AxisState::unhomed);
  EXPECT_THROW(rig.axis->move_absolute(10), DeviceError);
  rig.axis->home();  // moves away from the max limit: allowed
  rig.axis->move_absolute(10);
  EXPECT_NEAR(rig.carriage().position(), 10, 0.011);
}

TYPED_TEST_P(AxisConformance, EStopDuringMoveLatchesAlarm) {
  SimStageConfig p = TestPhysics();
  AxisRig rig = this->Make(TestCalibration(), p);
  rig.axis->home();
  rig.axis->move_absolute(10);
  rig.carriage().set_estop_after_steps(500);  // operator hits it 5 mm into the move
  try {
    rig.axis->move_absolute(60);
    FAIL() << "E-stop must abort the move";
  } catch (const DeviceError& e) {
    EXPECT_THAT(e.what(), HasSubstr("stage: alarm: E-stop pressed"));
  }
  EXPECT_EQ(rig.axis->state(), AxisState::alarm);
  EXPECT_NEAR(rig.carriage().position(), 15, 0.011);
  EXPECT_THROW(rig.axis->reset_alarm(), DeviceError);  // still pressed
  rig.carriage().set_estop(false);
  rig.axis->reset_alarm();
  rig.axis->home();
  rig.axis->move_absolute(20);
  EXPECT_NEAR(rig.carriage().position(), 20, 0.011);
}

TYPED_TEST_P(AxisConformance, BacklashCompensationFinishesFromOneSide) {
  for (bool compensate : {false, true}) {
    StepperConfig c = TestCalibration();
    c.backlash = {compensate, +1, 0.5};
    SimStageConfig p = TestPhysics();
    p.backlash = 0.02;
    AxisRig rig = this->Make(c, p);
    rig.axis->home();
    rig.axis->move_absolute(30);
    rig.axis->move_absolute(50);  // from below
    const double up = rig.carriage().position();
    rig.axis->move_absolute(70);
    rig.axis->move_absolute(50);  // from above
    const double down = rig.carriage().position();
    EXPECT_DOUBLE_EQ(rig.axis->position(), 50);
    if (compensate)
      EXPECT_NEAR(up - down, 0, 1e-9);
    else
      EXPECT_NEAR(down - up, 0.02, 1e-9);
  }
}

REGISTER_TYPED_TEST_SUITE_P(AxisConformance, RefusesMotionUntilHomed,
                            HomingLatchesSwitchEdgeFromEitherSide, MovesByOneStep,
                            RefusesTargetsOutsideSoftLimitsBeforeMoving,
                            LimitSwitchLatchesAlarmUntilResetAndRehomed,
                            EStopDuringMoveLatchesAlarm, BacklashCompensationFinishesFromOneSide);

}  // namespace calbench::rigs::testing
