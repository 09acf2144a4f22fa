// eval-chain run's argument checks: calibrations a protocol needs, --set
// (the run folder is rigs::CheckRunFolder's: tests/rigs/protocol/bench_test.cc,
// and run_test.cc through the app).
#include "apps/eval-chain/live_run.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "tests/apps/cal-intrinsics/run_app.h"

namespace calbench::evalchain {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

template <typename F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const RunArgumentError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ParseSettings, ReadsJsonValuesStringsAndDottedKeys) {
  const nlohmann::json p = ParseSettings({"samples=6", "noise.sigma_mm=0.1", "noise.on=true", "name=bath 21 C",
                                          "depths=[10,20]"});
  EXPECT_EQ(p.at("samples"), 6);
  EXPECT_DOUBLE_EQ(p.at("noise").at("sigma_mm").get<double>(), 0.1);
  EXPECT_EQ(p.at("noise").at("on"), true);
  EXPECT_EQ(p.at("name"), "bath 21 C");
  EXPECT_EQ(p.at("depths"), nlohmann::json::array({10, 20}));
  EXPECT_THAT(ErrorOf([] { ParseSettings({"samples"}); }), HasSubstr("--set samples: give key=value"));
  EXPECT_THAT(ErrorOf([] { ParseSettings({"=3"}); }), HasSubstr("give key=value"));
  EXPECT_THAT(ErrorOf([] { ParseSettings({"a..b=3"}); }), HasSubstr("an empty name in the key a..b"));
  EXPECT_THAT(ErrorOf([] { ParseSettings({"n=1", "n=2"}); }), HasSubstr("--set n is given twice"));
  EXPECT_THAT(ErrorOf([] { ParseSettings({"n=1", "n.m=2"}); }), HasSubstr("inside a setting given as a value"));
}

TEST(CheckCalibrations, NamesTheMissingOrUnreadableDocument) {
  const fs::path dir = apptest::FreshDir("eval_chain", "calibrations");
  const LiveProtocol needle{chain::ChainProtocol::kGrid, {},
                            {Calibration::kCameraIntrinsics, Calibration::kCameraToTransducer}};
  rigs::ChainCalibrations given;
  given.camera_intrinsics = dir / "camera.json";
  std::ofstream(given.camera_intrinsics) << "{}";
  EXPECT_THAT(ErrorOf([&] { CheckCalibrations(needle, given); }),
              HasSubstr("the grid protocol needs --camera-to-transducer FILE: the camera-to-transducer document"));
  given.camera_to_transducer = dir / "absent.json";
  EXPECT_THAT(ErrorOf([&] { CheckCalibrations(needle, given); }),
              HasSubstr("--camera-to-transducer " + (dir / "absent.json").string() + ": no such readable file"));
  given.camera_to_transducer = given.camera_intrinsics;
  given.marker_shape = given.camera_intrinsics;
  const std::vector<std::string> notes = CheckCalibrations(needle, given);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_THAT(notes[0], HasSubstr("--marker-shape " + given.marker_shape.string() + ": not used by the grid protocol"));
}

}  // namespace
}  // namespace calbench::evalchain
