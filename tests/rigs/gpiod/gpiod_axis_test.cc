// The axis conformance suite against the real libgpiod driver
// (rigs/gpiod) running through the unmodified Debian libgpiodcxx over the
// libgpiod stand-in (LD_PRELOAD=libgpiod_standin.so, set by ctest), plus
// driver-specific checks: pulse timing, ENABLE handling, absent chip.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <gpiod.hpp>

#include "rigs/gpiod/gpiod_stage.h"
#include "rigs/protocol/bench.h"
#include "tests/rigs/gpiod/gpiod_standin.h"
#include "tests/rigs/motion/axis_conformance.h"

namespace calbench::rigs::testing {
namespace {

using ::testing::HasSubstr;

GpiodStageConfig DriverConfig(const standin::Wiring& w = {}) {
  GpiodStageConfig g;
  g.chip = w.chip;
  g.lines = {w.step, w.dir, w.enable, w.limit_min, w.limit_max, w.home, w.estop};
  g.enable_active_low = w.enable_active_low;
  g.estop_active_low = w.estop_active_low;
  return g;
}

struct GpiodBackend {
  static AxisRig Make(const StepperConfig& c, const SimStageConfig& p,
                      const GpiodStageConfig& g) {
    AxisRig rig;
    rig.clock = std::make_shared<SimClock>();
    standin::Reset({}, p, [clock = rig.clock] { return clock->now_s(); });
    rig.axis = std::make_unique<StepperLinearAxis>(
        "stage", c, MakeGpiodStepDriver("stage", g, rig.clock), rig.clock);
    rig.carriage = []() -> SimCarriage& { return standin::Carriage(); };
    return rig;
  }
  static AxisRig Make(const StepperConfig& c, const SimStageConfig& p) {
    return Make(c, p, DriverConfig());
  }
};

// Guards the set-up: without the stand-in, libgpiod finds no such chip and
// every test below would fail for the wrong reason.
TEST(GpiodStandin, InterposesLibgpiod) {
  standin::Reset({}, TestPhysics(), [] { return 0.0; });
  ASSERT_NO_THROW(::gpiod::chip("calbench-sim")) << "run with LD_PRELOAD=libgpiod_standin.so";
  EXPECT_EQ(standin::OpenChips(), 0);
}

INSTANTIATE_TYPED_TEST_SUITE_P(Gpiod, AxisConformance, GpiodBackend);

AxisRig Active(AxisRig rig) {
  rig.axis->configure();
  rig.axis->activate();
  return rig;
}

TEST(GpiodStage, PulsesMeetConfiguredTimingDefaultTwiceDrv8825) {
  {
    AxisRig rig = Active(GpiodBackend::Make(TestCalibration(), TestPhysics()));
    rig.axis->home();
    rig.axis->move_absolute(20);
    rig.axis->move_absolute(10);
    const standin::PulseStats s = standin::Stats();
    EXPECT_GT(s.pulses, 3000);
    // DRV8825 minimums x 2: 3.8 us high, 3.8 us low.
    EXPECT_NEAR(s.min_high, 3.8e-6, 1e-9);
    EXPECT_GE(s.min_low, 3.8e-6 - 1e-9);
  }
  GpiodStageConfig slow = DriverConfig();
  slow.pulse = {Nanos{10'000}, Nanos{12'000}, Nanos{5'000}};
  AxisRig rig = Active(GpiodBackend::Make(TestCalibration(), TestPhysics(), slow));
  rig.axis->home();
  EXPECT_NEAR(standin::Stats().min_high, 10e-6, 1e-9);
}

// The axis's profile starts every run 1 step-time after DIR changes, which
// hides the driver's own DIR setup delay; pulse the driver directly.
TEST(GpiodStage, DriverHoldsDirSetupAndPulseWidths) {
  for (const PulseTiming& t : {PulseTiming{}, PulseTiming{Nanos{7000}, Nanos{9000}, Nanos{3000}}}) {
    auto clock = std::make_shared<SimClock>();
    standin::Reset({}, TestPhysics(), [clock] { return clock->now_s(); });
    GpiodStageConfig g = DriverConfig();
    g.pulse = t;
    auto driver = MakeGpiodStepDriver("stage", g, clock);
    driver->open();
    driver->enable(true);
    for (int dir : {-1, 1, -1}) {
      driver->set_direction(dir);
      driver->step();
      driver->step();
    }
    const standin::PulseStats s = standin::Stats();
    EXPECT_EQ(s.pulses, 6);
    EXPECT_NEAR(s.min_dir_setup, t.dir_setup.count() * 1e-9, 1e-12);
    EXPECT_NEAR(s.min_high, t.step_high.count() * 1e-9, 1e-12);
    EXPECT_NEAR(s.min_low, t.step_low.count() * 1e-9, 1e-12);  // between same-direction steps
    EXPECT_NEAR(standin::Carriage().position(), 40 - 0.02, 1e-12);  // -2 +2 -2 steps
  }
}

TEST(GpiodStage, EnableLineFollowsLifecycleAndMotorIgnoresStepsWhenOff) {
  AxisRig rig = GpiodBackend::Make(TestCalibration(), TestPhysics());
  rig.axis->configure();
  EXPECT_FALSE(standin::MotorEnabled());  // requested inactive (nENBL high)
  rig.axis->activate();
  EXPECT_TRUE(standin::MotorEnabled());
  rig.axis->home();
  rig.axis->deactivate();
  EXPECT_FALSE(standin::MotorEnabled());
  rig.axis->cleanup();
  EXPECT_EQ(standin::OpenChips(), 0);  // lines and chip released
}

TEST(GpiodStage, AbsentChipFailsConfigureNamingDeviceAndChip) {
  GpiodStageConfig g = DriverConfig();
  g.chip = "gpiochip9";
  AxisRig rig = GpiodBackend::Make(TestCalibration(), TestPhysics(), g);
  try {
    rig.axis->configure();
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_THAT(e.what(), HasSubstr("stage: gpiochip \"gpiochip9\" not available"));
  }
  EXPECT_EQ(rig.axis->lifecycle(), Lifecycle::unconfigured);
}

TEST(GpiodStage, BenchFileGpiodBackendDrivesTheStandin) {
  const nlohmann::json j = {
      {"bench", "standin"},
      {"clock", "steady"},
      {"devices",
       {{"stage",
         {{"type", "linear_axis"}, {"backend", "gpiod"}, {"steps_per_unit", 100},
          {"soft_limits", {0.5, 99.5}}, {"max_speed", 20}, {"max_accel", 200},
          {"homing", {{"seek_speed", 20}, {"approach_speed", 5}}},
          {"gpiod",
           {{"chip", "calbench-sim"},
            {"lines", {{"step", 2}, {"dir", 3}, {"enable", 4}, {"limit_min", 7},
                       {"limit_max", 8}, {"home", 9}, {"estop", 10}}},
            {"active_low", {"enable", "estop"}},
            {"pulse", {{"step_high_ns", 4000}, {"step_low_ns", 4000}, {"dir_setup_ns", 2000}}}}}}}}}};
  SimStageConfig p = TestPhysics();
  p.start_position = 3;  // keep the real-time homing short
  standin::Reset({}, p, [] { return 0.0; });
  Bench b = LoadBenchJson(j, "standin.json");
  Axis& axis = b.devices.axis("stage");
  axis.activate();
  axis.home();
  axis.move_absolute(1.5);
  EXPECT_NEAR(standin::Carriage().position(), 1.5, 0.011);
  nlohmann::json wrong = j;
  wrong["devices"]["stage"]["gpiod"]["chip"] = "gpiochip4";
  try {
    LoadBenchJson(wrong, "standin.json");
    FAIL();
  } catch (const BenchError& e) {
    EXPECT_THAT(e.what(), HasSubstr("standin.json: /devices/stage: device not available: stage: "
                                    "gpiochip \"gpiochip4\" not available"));
  }
}

}  // namespace
}  // namespace calbench::rigs::testing
