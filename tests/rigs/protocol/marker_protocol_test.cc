#include "rigs/protocol/marker_protocol.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

#include "libcal/io/document_error.h"
#include "libcal/io/metaimage.h"
#include "libcal/io/sha256.h"
#include "libcal/marker/volume_recording.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::TempDir;
using ::testing::AllOf;
using ::testing::HasSubstr;

const fs::path kFixtures = CALBENCH_FIXTURES_DIR;
constexpr double kPi = std::numbers::pi;

json ShippedBench() { return testing::ShippedBenchJson("marker-sim"); }

// Few frames and held-out locations: the run's logic, cheaply.
MarkerParams Small() {
  MarkerParams p;
  p.turns = 2;
  p.frames_per_turn = 24;
  p.validation_locations = 2;
  return p;
}

RunInfo InfoFor(const json& bench) { return {"test", "tester", "in-memory", Sha256Hex(bench.dump())}; }

RunResult RunMarker(const json& bench, const fs::path& run, bool resume, RunControl& control,
                    const MarkerParams& params = Small(), const MarkerProgress& progress = {}) {
  MarkerRig rig = LoadMarkerRigJson(bench, "test bench", kFixtures);
  return resume ? ResumeMarkerRun(rig, params, run, InfoFor(bench), control, progress)
                : StartMarkerRun(rig, params, run, InfoFor(bench), control, progress);
}

std::string Bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(MarkerRun, RecordsEveryLocationWithEncoderRollAndRidgesOfTheTwin) {
  TempDir dir;
  const json bench = ShippedBench();
  MarkerRig rig = LoadMarkerRigJson(bench, "test bench", kFixtures);
  RunControl control;
  std::vector<std::string> progress;
  // The roll reading against the twin's true roll, and the ridges against
  // the twin's noiseless ridges at the true location, frame by frame.
  double sum = 0, sum2 = 0, count = 0;
  const MarkerParams params = Small();
  const RunResult r = StartMarkerRun(rig, params, dir / "run", InfoFor(bench), control,
                                     [&](const std::string& line) { progress.push_back(line); });
  ASSERT_EQ(r.status, RunStatus::completed) << r.message;
  ASSERT_EQ(progress.size(), 17u);
  EXPECT_EQ(progress.front(), "calibration location 1/15 (x 0, z 50, phi 30 deg): 49 frames");
  EXPECT_THAT(progress.back(), AllOf(HasSubstr("validation location 2/2"), HasSubstr("25 frames")));

  const RidgeRecording rec = ReadRidgeRecording(MarkerRunRecording(dir / "run"));
  EXPECT_EQ(rec.shape_id, "stoll2012-example2");
  EXPECT_EQ(rec.ridges, 3);
  EXPECT_EQ(rec.ridge_noise_mm, 0.1);
  EXPECT_EQ(rec.provenance.fixture_ids, std::vector<std::string>{"stoll2012-example2"});
  ASSERT_EQ(rec.calibration.size(), 15u);
  ASSERT_EQ(rec.validation.size(), 2u);
  const std::vector<MarkerLocation> paper = PaperMarkerLocations();
  for (std::size_t m = 0; m < 15; ++m) {
    EXPECT_EQ(rec.calibration[m].where.x, paper[m].x);
    EXPECT_EQ(rec.calibration[m].where.phi, paper[m].phi);
    ASSERT_EQ(rec.calibration[m].samples.size(), 49u);
    // Two full turns from the start angle, in steps of 2 pi / 24 (one motor
    // step of quantisation: 1 / 2546.5 rad).
    const auto& s = rec.calibration[m].samples;
    EXPECT_NEAR(s.front().theta, 0.1, 0.5 / 2546.5);
    EXPECT_NEAR(s.back().theta - s.front().theta, 4 * kPi, 1.0 / 2546.5);
  }
  // Replay against the twin: the ridges are the true shape at the encoder
  // roll plus the marker offset, with noise delta l and the axis noise
  // (rho sigma_axis = 0.012 mm common to all ridges), so the residual's std
  // is sqrt(0.1^2 + 0.012^2) = 0.1007 mm; the roll error (backlash taken up,
  // jitter 0.0002 rad, a half motor step) moves l by f' * error, < 0.01 mm.
  for (const LocationRecording& l : rec.calibration) {
    for (const RidgeSample& s : l.samples) {
      const Eigen::VectorXd e = s.l - rig.twin->TrueRidges(l.where, s.theta, rig.marker_offset_mm);
      for (Eigen::Index i = 0; i < e.size(); ++i) {
        sum += e(i), sum2 += e(i) * e(i), count += 1;
      }
    }
  }
  const double mean = sum / count, sd = std::sqrt(sum2 / count - mean * mean);
  // The robot's placement (repeatability 0.03 mm) moves the marker along the
  // shaft by as much: the mean is the offset within that; sd within 5 %
  // (2205 residuals: its standard error is 1.5 %).
  EXPECT_NEAR(mean, 0, 0.05);
  EXPECT_NEAR(sd, 0.1007, 0.05 * 0.1007);
  // The run log: one sample per location, in protocol order.
  const std::vector<json> samples = ReadSamples(MarkerRunLog(dir / "run"));
  ASSERT_EQ(samples.size(), 17u);
  EXPECT_EQ(samples[0].at("measured"), 49);
  EXPECT_EQ(samples[16].at("tags").at("set"), "validation");
  EXPECT_EQ(MarkerParamsFromRun(dir / "run").frames_per_turn, 24);
}

TEST(MarkerRun, TrueRollFollowsTheEncoderWithinTheAxisErrors) {
  MarkerRig rig = LoadMarkerRigJson(ShippedBench(), "test bench", kFixtures);
  Axis& roll = rig.bench.devices.axis(rig.roll_axis);
  roll.activate();  // configured by the loader
  roll.home();
  double worst = 0;
  for (int j = 0; j <= 48; ++j) {
    roll.move_absolute(0.1 + j * kPi / 12, {.key = static_cast<uint64_t>(j)});
    worst = std::max(worst, std::abs(rig.TrueRoll() - roll.position()));
  }
  // Homing latch (approach 0.05 rad/s) + jitter 0.0002 rad (1 sigma) + the
  // take-up of backlash: a few milliradians at most, never zero.
  EXPECT_GT(worst, 0);
  EXPECT_LT(worst, 0.005);
}

TEST(MarkerRun, ARidgeSourceThatStopsAnsweringIsNamedAndTheResumedRunLosesNothing) {
  TempDir dir;
  json bench = ShippedBench();
  RunControl control;
  // Calibration locations have 49 frames: the source fails in location 3.
  json failing = bench;
  failing["marker"]["ridges"]["sim"]["stop_answering_after"] = 3 * 49 + 10;
  {
    MarkerRig rig = LoadMarkerRigJson(failing, "test bench", kFixtures);
    const RunResult r = StartMarkerRun(rig, Small(), dir / "run", InfoFor(bench), control);
    EXPECT_EQ(r.status, RunStatus::failed);
    EXPECT_THAT(r.message, AllOf(HasSubstr("ridge_volume"), HasSubstr("stopped answering")));
    // Everything stopped: the robot and the source go down with the run.
    EXPECT_EQ(rig.ridges->lifecycle(), Lifecycle::inactive);
    EXPECT_EQ(rig.bench.devices.robots.at(rig.robot)->lifecycle(), Lifecycle::inactive);
  }
  const RidgeRecording partial = ReadRidgeRecording(MarkerRunRecording(dir / "run"));
  ASSERT_EQ(partial.calibration.size(), 3u);
  const std::string first = Bytes(dir / "run" / "locations" / "calibration-00.json");
  EXPECT_FALSE(fs::exists(dir / "run" / "locations" / "calibration-03.json"));

  // The source answers again (the bench file is the same): resume.
  const RunResult r = RunMarker(bench, dir / "run", true, control);
  ASSERT_EQ(r.status, RunStatus::completed) << r.message;
  const RidgeRecording full = ReadRidgeRecording(MarkerRunRecording(dir / "run"));
  ASSERT_EQ(full.calibration.size(), 15u);
  ASSERT_EQ(full.validation.size(), 2u);
  EXPECT_EQ(Bytes(dir / "run" / "locations" / "calibration-00.json"), first);  // never re-recorded
  for (std::size_t m = 0; m < 3; ++m) {
    for (std::size_t j = 0; j < partial.calibration[m].samples.size(); ++j) {
      EXPECT_EQ(full.calibration[m].samples[j].l, partial.calibration[m].samples[j].l);
    }
  }
  EXPECT_EQ(ReadSamples(MarkerRunLog(dir / "run")).size(), 17u);  // each location once
}

TEST(MarkerRun, ResumeAfterAKillRecordsWhatAnUninterruptedRunRecords) {
  TempDir dir;
  const json bench = ShippedBench();
  RunControl control;
  ASSERT_EQ(RunMarker(bench, dir / "a", false, control).status, RunStatus::completed);
  // Steps: 0 home, then per location checkpoint, move, acquire (1 + 3m):
  // killed before the acquire of location 4.
  testing::RunAndKillAt([&](RunControl& c) { RunMarker(bench, dir / "b", false, c); }, 1 + 3 * 4 + 2);
  ASSERT_EQ(RunMarker(bench, dir / "b", true, control).status, RunStatus::completed);
  const RidgeRecording a = ReadRidgeRecording(MarkerRunRecording(dir / "a"));
  const RidgeRecording b = ReadRidgeRecording(MarkerRunRecording(dir / "b"));
  ASSERT_EQ(a.calibration.size(), b.calibration.size());
  ASSERT_EQ(a.validation.size(), b.validation.size());
  // The roll axis and the ridge noise are keyed to the step and frame: the
  // readings are identical; the robot twin draws its repeatability (0.03
  // mm) per move of a process, so a location placed after the resume sits
  // within twice that of the uninterrupted one, and so do its ridges.
  for (std::size_t m = 0; m < a.calibration.size(); ++m) {
    ASSERT_EQ(a.calibration[m].samples.size(), b.calibration[m].samples.size());
    for (std::size_t j = 0; j < a.calibration[m].samples.size(); ++j) {
      EXPECT_EQ(a.calibration[m].samples[j].theta, b.calibration[m].samples[j].theta);
      const double d = (a.calibration[m].samples[j].l - b.calibration[m].samples[j].l).cwiseAbs().maxCoeff();
      if (m < 4) {
        EXPECT_EQ(d, 0) << "location " << m << " was recorded before the kill";
      }
      EXPECT_LT(d, 0.1) << "location " << m;
    }
  }
}

TEST(MarkerRun, StartRefusesAFolderHoldingARun) {
  TempDir dir;
  const json bench = ShippedBench();
  RunControl control;
  control.abort_requested = true;  // a run that stops at once still leaves its log
  EXPECT_EQ(RunMarker(bench, dir / "run", false, control).status, RunStatus::aborted);
  EXPECT_THROW(RunMarker(bench, dir / "run", false, control), ProtocolError);
}

TEST(MarkerBench, ConfiguredButAbsentOrMisnamedDevicesAreErrors) {
  const auto expect_error = [](const json& bench, const std::vector<std::string>& parts) {
    try {
      LoadMarkerRigJson(bench, "marker-bench.json", kFixtures);
      ADD_FAILURE() << "no error for " << parts.front();
    } catch (const BenchError& e) {
      for (const std::string& p : parts) EXPECT_THAT(e.what(), HasSubstr(p));
    }
  };
  json b = ShippedBench();
  b["devices"]["marker_robot"]["absent"] = true;
  expect_error(b, {"marker_robot"});
  b = ShippedBench();
  b["marker"]["ridges"]["sim"]["absent"] = true;
  expect_error(b, {"marker-bench.json", "/marker/ridges", "ridge_volume", "not found"});
  b = ShippedBench();
  b["marker"]["roll_axis"] = "turntable";
  expect_error(b, {"/marker/roll_axis", "\"turntable\" is not a rotary_axis"});
  b = ShippedBench();
  b["marker"]["robot"] = "marker_roll";
  expect_error(b, {"/marker/robot", "not a robot"});
  b = ShippedBench();
  b["marker"]["ridges"]["backend"] = "philips";
  expect_error(b, {"/marker/ridges/backend", "not available"});
  b = ShippedBench();
  b["marker"]["shape"] = "no-such-marker";
  expect_error(b, {"/marker/shape", "no-such-marker"});
  b = ShippedBench();
  b["marker"]["acquisition"]["turns"] = 1.5;
  expect_error(b, {"/marker/acquisition", "at least 2 full turns"});
  // A typo'd member is named, never a silent default (the twin's
  // manufacturing error, the ridge noise, the offset the test needs).
  b = ShippedBench();
  b["marker"]["marker_ofset_mm"] = 1.5;
  expect_error(b, {"marker-bench.json", "/marker/marker_ofset_mm", "a typo?", "marker_offset_mm"});
  b = ShippedBench();
  b["marker"]["twin"]["manufacturing_peak"] = 0.3;
  expect_error(b, {"/marker/twin/manufacturing_peak", "a typo?", "manufacturing_peak_mm"});
  b = ShippedBench();
  b["marker"]["ridges"]["ridge_noise"] = 0.1;
  expect_error(b, {"/marker/ridges/ridge_noise", "a typo?", "ridge_noise_mm"});
  b = ShippedBench();
  b["marker"]["ridges"]["sim"]["stop_answering"] = 3;
  expect_error(b, {"/marker/ridges/sim/stop_answering", "a typo?"});
}

// A bench file on disk: its hash in the rig (the resume check), a missing
// file or broken JSON named.
TEST(MarkerBench, LoadsAFileWithItsHashAndNamesAnUnreadableOne) {
  TempDir dir;
  const fs::path file = testing::WriteJson(dir / "marker.json", ShippedBench());
  EXPECT_EQ(LoadMarkerRig(file, kFixtures).bench.sha256, Sha256File(file));
  std::ofstream(dir / "broken.json") << "{\"devices\": {";
  EXPECT_THAT([&] { LoadMarkerRig(dir / "broken.json", kFixtures); },
              ::testing::ThrowsMessage<BenchError>(HasSubstr("broken.json")));
  EXPECT_THAT([&] { LoadMarkerRig(dir / "absent.json", kFixtures); },
              ::testing::ThrowsMessage<BenchError>(HasSubstr("absent.json")));
}

// A resume of a folder that holds no run is refused before anything is
// written there (no stray locations/ folder for a mistyped path).
TEST(MarkerRun, AResumeWithoutARunIsRefusedWritingNothing) {
  TempDir dir;
  RunControl control;
  EXPECT_THAT([&] { RunMarker(ShippedBench(), dir / "typo", true, control); },
              ::testing::ThrowsMessage<ProtocolError>(HasSubstr("holds no run to resume")));
  EXPECT_FALSE(fs::exists(dir / "typo"));
}

TEST(MarkerProtocol, TurnsBeyondTheRollAxisSoftLimitsAreRefused) {
  MarkerRig rig = LoadMarkerRigJson(ShippedBench(), "test bench", kFixtures);
  MarkerParams p = Small();
  p.turns = 4;  // 8 pi + 0.1 > 20 rad
  try {
    MakeMarkerProtocol(p, rig.roll_axis, rig.bench.devices.axis(rig.roll_axis));
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("marker_roll"), HasSubstr("soft limits [0, 20]")));
  }
  const Protocol ok = MakeMarkerProtocol(Small(), rig.roll_axis, rig.bench.devices.axis(rig.roll_axis));
  EXPECT_EQ(ok.steps.size(), 1u + 3 * 17);
  // The turn device exists only during a run: one problem per location.
  const std::vector<std::string> problems = CheckProtocol(ok, rig.bench.devices);
  ASSERT_EQ(problems.size(), 17u);
  EXPECT_THAT(problems.front(), HasSubstr(kMarkerTurnDevice));
}

// ---------------------------------------------------------------- kept volumes

// The shipped volume-twin bench in a smaller box (55 % of its voxels).
json VolumeBench() {
  json bench = testing::ShippedBenchJson("marker-volume-sim");
  bench["marker"]["ridges"]["volume_twin"]["roi_voxels"] = {64, 40, 80};
  return bench;
}

// A run of the volume bench that stops after its first `locations`
// calibration locations (steps: 0 home, then checkpoint, move, acquire per
// location: aborted at the checkpoint of the next one).
RunResult RunVolumesFor(const json& bench, const fs::path& run, int locations) {
  MarkerParams p = Small();
  p.validation_locations = 0;
  p.keep_volumes = true;
  RunControl control;
  const std::size_t stop = 1 + 3 * std::size_t(locations);
  control.before_step = [&](std::size_t step) {
    if (step == stop) control.abort_requested = true;
  };
  return RunMarker(bench, run, false, control, p);
}

// keep_volumes on the volume-twin bench, one location of 2 turns of 24
// frames: one compressed 8-bit MetaImage per frame on the manifest's grid,
// the manifest holding the location, the encoder readings that
// ridges.json holds and what tracking them needs; read back and tracked
// from the files (the way cal-marker calibrate --volumes does) they give
// exactly the ridge frames the live run recorded, so the files hold the
// voxels the bench tracked. And the volume images the shaft where the
// manifest says: the steel's top surface (1.5 mm from the axis toward the
// apex, at the location's reference point) is bright, the volume's median
// is speckle and noise.
TEST(MarkerRun, KeptVolumesRoundTripWithTheirManifest) {
  TempDir dir;
  const fs::path run = dir / "run";
  ASSERT_EQ(RunVolumesFor(VolumeBench(), run, 1).status, RunStatus::aborted);
  const RidgeRecording live = ReadRidgeRecording(MarkerRunRecording(run));
  ASSERT_EQ(live.calibration.size(), 1u);
  const LocationRecording& rec = live.calibration[0];
  const fs::path folder = MarkerRunVolumes(run) / "calibration-00";
  const VolumeLocationManifest m = ReadVolumeManifest(folder);
  EXPECT_EQ(m.set, "calibration");
  EXPECT_EQ(m.index, 0);
  EXPECT_EQ(m.shape_id, "stoll2012-example2");
  EXPECT_EQ(m.ridges, 3);
  EXPECT_EQ(m.ridge_noise_mm, live.ridge_noise_mm);
  EXPECT_EQ(m.where.x, rec.where.x);
  EXPECT_EQ(m.where.z, rec.where.z);
  EXPECT_EQ(m.where.phi, rec.where.phi);
  EXPECT_EQ(m.size, (std::array<int, 3>{64, 40, 80}));  // the bench's box
  EXPECT_NEAR(m.tip_direction_im.dot(Eigen::Vector3d(0, std::cos(rec.where.phi), std::sin(rec.where.phi))), 1, 1e-12);
  ASSERT_EQ(m.frames.size(), rec.samples.size());
  ASSERT_EQ(m.frames.size(), 49u);
  for (std::size_t k = 0; k < m.frames.size(); ++k) {
    EXPECT_EQ(m.frames[k].theta, rec.samples[k].theta) << k;
    EXPECT_EQ(m.frames[k].t, 0);
  }
  int bright = 0;
  for (std::size_t k = 0; k < m.frames.size(); k += 12) {
    const fs::path file = folder / m.frames[k].file;
    const std::string bytes = Bytes(file);
    EXPECT_THAT(bytes, HasSubstr("CompressedData = True"));
    EXPECT_LT(bytes.size(), 64u * 40 * 80);  // below the raw 8-bit size
    const Volume v = ReadVolumeFile(file.string());
    EXPECT_EQ(v.size, m.size);
    EXPECT_EQ(v.spacing, m.spacing);
    EXPECT_EQ(v.origin, m.origin_im);
    EXPECT_EQ(ReadMetaImage(file.string()).element_type, MetaElementType::kUchar);
    std::vector<float> sorted = v.data;
    std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
    const float median = sorted[sorted.size() / 2];
    const Eigen::Vector3d axis_point(m.where.x, 0, m.where.z), u = m.tip_direction_im;
    Eigen::Vector3d to_apex = m.apex_im - axis_point;
    to_apex = (to_apex - to_apex.dot(u) * u).normalized();
    float top = 0;
    for (double s = -0.6; s <= 0.6; s += 0.1) top = std::max(top, v.Sample(axis_point + (1.5 + s) * to_apex));
    EXPECT_GT(top, median + 60) << file;
    bright += top > median + 60;
  }
  EXPECT_EQ(bright, 5);
  const PoseSolver solver(ReadMarkerShapeFile((kFixtures / "markers/stoll2012-example2.json").string()));
  const TurnTrack back =
      TrackRecordedLocation(solver, m, [&](std::size_t k) { return ReadRecordedVolume(m, folder, k); });
  int tracked = 0;
  for (std::size_t k = 0; k < m.frames.size(); ++k) {
    const Eigen::VectorXd& a = rec.samples[k].l;
    const Eigen::VectorXd& b = back.recording.samples[k].l;
    ASSERT_EQ(a.size(), b.size());
    for (long i = 0; i < a.size(); ++i) {
      if (std::isnan(a[i])) EXPECT_TRUE(std::isnan(b[i])) << k;
      else EXPECT_EQ(a[i], b[i]) << k;
    }
    tracked += a.allFinite();
  }
  EXPECT_GT(tracked, 0);
}

// keep_volumes needs a source that images volumes; its parameter is
// optional in a run log from before it (false), and a bench may set it.
TEST(MarkerRun, KeepVolumesNeedsTheVolumeTwinAndIsOptionalInAFile) {
  TempDir dir;
  MarkerParams p = Small();
  p.keep_volumes = true;
  RunControl control;
  try {
    RunMarker(ShippedBench(), dir / "run", false, control, p);
    ADD_FAILURE() << "no error";
  } catch (const ProtocolError& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("keep_volumes"), HasSubstr("ridge_volume"), HasSubstr("volume-twin")));
  }
  EXPECT_FALSE(fs::exists(dir / "run" / "run.jsonl"));
  json j = ToJson(Small());
  EXPECT_EQ(j.at("keep_volumes"), false);
  j.erase("keep_volumes");
  EXPECT_FALSE(MarkerParamsFromJson(j).keep_volumes);
  j["keep_volumes"] = "yes";
  EXPECT_THROW(MarkerParamsFromJson(j), std::invalid_argument);
  json bench = VolumeBench();
  bench["marker"]["acquisition"]["keep_volumes"] = true;
  EXPECT_TRUE(LoadMarkerRigJson(bench, "test bench", kFixtures).acquisition.keep_volumes);
}

}  // namespace
}  // namespace calbench::rigs
