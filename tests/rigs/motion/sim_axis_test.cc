// The axis conformance suite on the simulated twin, plus twin-only
// behaviour: lost steps, jitter, settle time, profile timing, lifecycle.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "rigs/motion/sim_stage.h"
#include "rigs/motion/trapezoid.h"
#include "tests/rigs/motion/axis_conformance.h"

namespace calbench::rigs::testing {
namespace {

struct SimBackend {
  static AxisRig Make(const StepperConfig& c, const SimStageConfig& p) {
    AxisRig rig;
    rig.clock = std::make_shared<SimClock>();
    auto stage = MakeSimStage<LinearAxis>("stage", c, p, rig.clock);
    rig.axis = std::move(stage.axis);
    rig.carriage = [carriage = stage.carriage]() -> SimCarriage& { return *carriage; };
    return rig;
  }
};
INSTANTIATE_TYPED_TEST_SUITE_P(Sim, AxisConformance, SimBackend);

AxisRig HomedRig(StepperConfig c = TestCalibration(), SimStageConfig p = TestPhysics()) {
  AxisRig rig = SimBackend::Make(c, p);
  rig.axis->configure();
  rig.axis->activate();
  rig.axis->home();
  return rig;
}

TEST(TrapezoidProfile, MatchesClosedFormTimes) {
  // 100 mm at 20 mm/s, 200 mm/s^2: 0.1 s ramps covering 1 mm each, then
  // 98 mm cruise = 4.9 s; total 5.1 s.
  const TrapezoidProfile p(100, 20, 200);
  EXPECT_NEAR(p.duration(), 5.1, 1e-12);
  EXPECT_NEAR(p.time_at(1), 0.1, 1e-12);
  EXPECT_NEAR(p.time_at(50), 0.1 + 49.0 / 20, 1e-12);
  EXPECT_NEAR(p.time_at(99.5), 5.1 - std::sqrt(2 * 0.5 / 200), 1e-12);
  // Triangle: 0.5 mm never reaches 20 mm/s; v_peak = sqrt(a d) = 10 mm/s.
  const TrapezoidProfile t(0.5, 20, 200);
  EXPECT_NEAR(t.peak_speed(), 10, 1e-12);
  EXPECT_NEAR(t.duration(), 2 * 10.0 / 200, 1e-12);
}

TEST(SimStage, MoveTakesProfileTimePlusSettleOnSimulatedClock) {
  AxisRig rig = HomedRig();
  const auto t0 = rig.clock->now_s();
  rig.axis->move_absolute(50);
  // 5000 steps at 2000 steps/s, 20000 steps/s^2, then 50 ms settle.
  const double expected = TrapezoidProfile(5000, 2000, 20000).duration() + 0.05;
  EXPECT_NEAR(rig.clock->now_s() - t0, expected, 1e-6);
}

TEST(SimStage, DrivingPastSpeedLimitLosesSteps) {
  SimStageConfig p = TestPhysics();
  p.speed_limit = 10;  // the motor stalls above 10 mm/s
  AxisRig rig = HomedRig(TestCalibration(), p);  // homing seeks at 10 mm/s: fine
  EXPECT_EQ(rig.carriage().lost_steps(), 0);
  rig.axis->move_absolute(20, {5, 0});
  EXPECT_EQ(rig.carriage().lost_steps(), 0);
  EXPECT_NEAR(rig.carriage().position(), 20, 1e-9);
  rig.axis->move_absolute(80, {20, 0});
  EXPECT_GT(rig.carriage().lost_steps(), 1000);
  EXPECT_DOUBLE_EQ(rig.axis->position(), 80);  // open loop: the axis does not know
  EXPECT_LT(rig.carriage().position(), 80 - 10);
}

TEST(SimStage, JitterHasConfiguredSpread) {
  SimStageConfig p = TestPhysics();
  p.position_noise = 0.001;
  AxisRig rig = HomedRig(TestCalibration(), p);
  double sum = 0, sum2 = 0;
  const int n = 400;
  for (int i = 0; i < n; ++i) {
    rig.axis->move_absolute(i % 2 ? 20 : 21);
    const double e = rig.carriage().position() - rig.axis->position();
    sum += e;
    sum2 += e * e;
  }
  const double sd = std::sqrt(sum2 / n - (sum / n) * (sum / n));
  EXPECT_NEAR(sd, 0.001, 0.0002);
  EXPECT_NEAR(sum / n, 0, 0.0002);
}

// A resumed run re-homes and replays only the last moves before it goes on;
// the rest it comes to with must not depend on how many moves (and draws)
// the process made before, only on the move's key (its protocol step).
TEST(SimStage, JitterIsKeyedToTheMoveNotToTheMovesBeforeIt) {
  SimStageConfig p = TestPhysics();
  p.position_noise = 0.001;
  AxisRig uninterrupted = HomedRig(TestCalibration(), p);
  for (uint64_t k = 1; k <= 6; ++k) uninterrupted.axis->move_absolute(10.0 + 5 * k, {.key = k});
  uninterrupted.axis->move_absolute(50, {.key = 7});
  uninterrupted.axis->move_absolute(25, {.key = 8});
  AxisRig resumed = HomedRig(TestCalibration(), p);  // a fresh process
  resumed.axis->move_absolute(50, {.key = 7});
  resumed.axis->move_absolute(25, {.key = 8});
  EXPECT_EQ(resumed.carriage().position(), uninterrupted.carriage().position());
  // The key matters: the same move under another key rests elsewhere.
  resumed.axis->move_absolute(50, {.key = 7});
  resumed.axis->move_absolute(25, {.key = 9});
  EXPECT_NE(resumed.carriage().position(), uninterrupted.carriage().position());
  EXPECT_NEAR(resumed.carriage().position(), uninterrupted.carriage().position(), 0.01);
}

TEST(SimStage, LifecycleOrderIsEnforcedAndNamed) {
  AxisRig rig = SimBackend::Make(TestCalibration(), TestPhysics());
  EXPECT_EQ(rig.axis->state(), AxisState::disabled);
  EXPECT_THROW(rig.axis->activate(), DeviceError);
  rig.axis->configure();
  EXPECT_THROW(rig.axis->home(), DeviceError);
  rig.axis->activate();
  rig.axis->home();
  rig.axis->deactivate();
  EXPECT_EQ(rig.axis->state(), AxisState::disabled);
  rig.axis->activate();
  EXPECT_EQ(rig.axis->state(), AxisState::unhomed);  // zero lost while de-energised
}

TEST(SimStage, AbsentDeviceFailsConfigureNamingIt) {
  SimStageConfig p = TestPhysics();
  p.absent = true;
  AxisRig rig = SimBackend::Make(TestCalibration(), p);
  try {
    rig.axis->configure();
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.device(), "stage");
    EXPECT_THAT(e.what(), ::testing::HasSubstr("stage: "));
  }
  EXPECT_EQ(rig.axis->lifecycle(), Lifecycle::unconfigured);
}

TEST(SimStage, HomeSwitchNeverFoundLatchesAlarm) {
  SimStageConfig p = TestPhysics();
  p.home_switch = -100;  // beyond the 108.9 mm seek range from x = 40
  p.limit_min = -200;
  AxisRig rig = SimBackend::Make(TestCalibration(), p);
  rig.axis->configure();
  rig.axis->activate();
  EXPECT_THROW(rig.axis->home(), DeviceError);
  EXPECT_EQ(rig.axis->state(), AxisState::alarm);
  EXPECT_THAT(rig.axis->alarm_reason(), ::testing::HasSubstr("home switch not found"));
}

TEST(SimStage, StopEndsMoveAtNextStep) {
  // Stop once the carriage passes 30 mm (the twin is driven from this thread,
  // so stop() is called from inside the step loop, as another thread would).
  SimStageConfig p = TestPhysics();
  struct StopAt : StepDriver {
    StepDriver* inner;
    Axis* axis;
    std::function<double()> where;
    bool armed = false;
    void open() override { inner->open(); }
    void close() override {}
    void enable(bool on) override { inner->enable(on); }
    void set_direction(int d) override { inner->set_direction(d); }
    void step() override {
      inner->step();
      if (armed && where() >= 30) axis->stop();
    }
    AxisInputs inputs() override { return inner->inputs(); }
  };
  auto clock = std::make_shared<SimClock>();
  auto carriage = std::make_shared<SimCarriage>(p);
  SimStepDriver sim("stage", carriage, clock);
  auto wrapper = std::make_unique<StopAt>();
  StopAt* w = wrapper.get();
  w->inner = &sim;
  w->where = [carriage] { return carriage->position(); };
  StepperLinearAxis axis("stage", TestCalibration(), std::move(wrapper), clock);
  w->axis = &axis;
  axis.configure();
  axis.activate();
  axis.home();
  w->armed = true;
  axis.move_absolute(60);
  EXPECT_EQ(axis.state(), AxisState::idle);
  EXPECT_NEAR(axis.position(), 30, 1e-9);
  EXPECT_NEAR(carriage->position(), 30, 1e-9);
  w->armed = false;
  axis.move_absolute(50);  // the next move runs normally
  EXPECT_NEAR(carriage->position(), 50, 1e-9);
}

TEST(SimStage, ConfigValidationNamesDevice) {
  StepperConfig c = TestCalibration();
  c.steps_per_unit = 0;
  EXPECT_THROW(SimBackend::Make(c, TestPhysics()), DeviceError);
  c = TestCalibration();
  c.limits.soft_min = 200;
  EXPECT_THROW(SimBackend::Make(c, TestPhysics()), DeviceError);
}

TEST(SimInterferometer, AddsReproducibleNoise) {
  auto carriage = std::make_shared<SimCarriage>(TestPhysics());
  SimInterferometer ifm("ifm", carriage, 0.0005, 7);
  ifm.configure();
  ifm.activate();
  EXPECT_EQ(ifm.measure(3), ifm.measure(3));  // same sample key, same value
  double sum2 = 0;
  for (int k = 0; k < 2000; ++k) sum2 += std::pow(ifm.measure(k) - 40, 2);
  EXPECT_NEAR(std::sqrt(sum2 / 2000), 0.0005, 0.00003);
}

}  // namespace
}  // namespace calbench::rigs::testing
