// cal-wedge end to end on short simulated runs of the wedge-sim bench (four
// stage positions, well under a second each): the document against the
// run's truth/, the speed-of-sound warning and its correction, and each bad
// input refused by name with nothing written.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <string>

#include "libcal/camera/opencv_api.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"
#include "libcal/ultrasound/wedge_solver.h"
#include "rigs/protocol/wedge_protocol.h"
#include "tests/libcal/report/report_checks.h"
#include "tests/apps/cal-intrinsics/run_app.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::AllOf;
using ::testing::HasSubstr;

const fs::path kFixtures = CALBENCH_FIXTURES_DIR;
const fs::path kApp = fs::path(CALBENCH_BINARY_DIR) / "apps/cal-wedge/cal-wedge";

using Result = apptest::AppResult;

Result RunApp(const std::string& args) { return apptest::RunPiped(kApp.string(), args); }

void WriteText(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }

struct Truth {
  UltrasoundCalibration calibration;
  int width = 0, height = 0;
};

Truth ReadTruth(const fs::path& run) {
  const json t = ReadJsonFile((run / "truth/imaging.json").string());
  const json m = ReadJsonFile((run / "manifest.json").string());
  Truth out;
  out.calibration.T_transducer_image = rigs::TransformFromJson(t.at("T_transducer_image"));
  out.calibration.scale_u_mm = t.at("pixel_spacing_mm").at(0);
  out.calibration.scale_v_mm = t.at("pixel_spacing_mm").at(1);
  out.width = m.at("frames").at(0).at("image_size").at(0);
  out.height = m.at("frames").at(0).at("image_size").at(1);
  return out;
}

UltrasoundCalibration CalibrationOf(const CalibrationDocument& doc) {
  UltrasoundCalibration c;
  c.T_transducer_image = doc.FindTransform("T_transducer_image")->transform;
  c.scale_u_mm = doc.results.at("pixel_spacing_mm").at("u");
  c.scale_v_mm = doc.results.at("pixel_spacing_mm").at("v");
  return c;
}

class CalWedgeApp : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("cal-wedge-test-" + std::to_string(getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    bench_ = new json(ReadJsonFile((kFixtures / "benches/wedge-sim.json").string()));
    const Result r = RunApp("--bench wedge-sim --positions 4 --run-dir " + Path("good-run") + " -o " +
                            Path("good.json") + " --report " + Path("report"));
    ASSERT_EQ(r.status, 0) << r.output;
    good_output_ = new std::string(r.output);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete bench_;
    delete good_output_;
  }
  static std::string Path(const std::string& name) { return (*dir_ / name).string(); }
  // A copy of the shipped bench with one change.
  static std::string Bench(const std::string& name, const json& patch) {
    json b = *bench_;
    b.merge_patch(patch);
    WriteText(*dir_ / ("bench-" + name + ".json"), b.dump(2));
    return Path("bench-" + name + ".json");
  }
  static fs::path CopyOfGoodRun(const std::string& name) {
    fs::copy(*dir_ / "good-run", *dir_ / name, fs::copy_options::recursive);
    return *dir_ / name;
  }

  static fs::path* dir_;
  static json* bench_;
  static std::string* good_output_;
};
fs::path* CalWedgeApp::dir_ = nullptr;
json* CalWedgeApp::bench_ = nullptr;
std::string* CalWedgeApp::good_output_ = nullptr;

// The truth is recovered within what the document's covariance says: the
// reconstruction error at the five image points within 3x the predicted
// RMS (a sum of ~15 squared Gaussians exceeds 9x its mean with probability
// < 1e-6) and under the 0.3 mm; each twist component within 4
// sigma of the document's 6x6 covariance. The scanner's spacing is used as
// is: the medium's speed of sound is the assumed one, so it is the truth.
TEST_F(CalWedgeApp, RecoversTheTruthWithinItsCovariance) {
  const CalibrationDocument doc = ReadDocument(Path("good.json"));
  EXPECT_EQ(doc.kind, DocumentKind::kImageToTransducer);
  const Truth truth = ReadTruth(Path("good-run"));
  const UltrasoundCalibration estimate = CalibrationOf(doc);
  EXPECT_NEAR(estimate.scale_u_mm, truth.calibration.scale_u_mm, 1e-9);
  EXPECT_NEAR(estimate.scale_v_mm, truth.calibration.scale_v_mm, 1e-9);
  const double error = ReconstructionErrorRms(estimate, truth.calibration, truth.width, truth.height);
  const double predicted = doc.results.at("predicted_reconstruction_rms_mm");
  EXPECT_GT(predicted, 0.005);
  EXPECT_LT(error, 3 * predicted);
  EXPECT_LT(error, 0.3);
  const NamedTransform& T = *doc.FindTransform("T_transducer_image");
  ASSERT_TRUE(T.covariance.has_value());
  EXPECT_EQ(T.covariance->side, PerturbationSide::kLeft);
  const Vector6d xi = (truth.calibration.T_transducer_image * estimate.T_transducer_image.inverse()).Log();
  for (int i = 0; i < 6; ++i) EXPECT_LT(std::abs(xi(i)), 4 * std::sqrt(T.covariance->matrix(i, i))) << i;
  EXPECT_EQ(doc.results.at("speed_of_sound").at("used_m_s"), 1540);
  ASSERT_EQ(doc.residuals.size(), 5u);
  for (const ResidualSummary& s : doc.residuals) EXPECT_GE(s.max, s.rms) << s.name;
  EXPECT_THAT(*good_output_, AllOf(HasSubstr("frame-003: 5/5 faces"), HasSubstr("lateral-rise:"),
                                   HasSubstr("differential solve"), HasSubstr("joint refinement")));
  EXPECT_THAT(*good_output_, ::testing::Not(HasSubstr("warning")));
  // Every figure drawn; the face lines are coloured over the grey image.
  const std::set<std::string> figures = reporttest::ExpectReportComplete(*dir_ / "report");
  EXPECT_THAT(figures, ::testing::IsSupersetOf({"bmode_faces.png", "scene.png"}));
}

// Water at about 20 deg C instead of the scanner's 1540 m/s: the residuals
// show it, and --estimate-speed-of-sound finds the medium's speed within 4
// sigma (plus 0.05 %, 0.74 m/s: the scale error a 0.015 mm depth bias of
// the echo locator makes over the faces' 30 mm depth, well inside the
// issue's 0.05 mm face-depth budget) and the truth within the covariance
// again.
TEST_F(CalWedgeApp, AWrongSpeedOfSoundIsDetectedAndCorrectedOnRequest) {
  const std::string bench = Bench("slow", {{"wedge", {{"medium", {{"speed_of_sound", 1480}}}}}});
  const Result warned = RunApp("--bench " + bench + " --positions 4 --run-dir " + Path("slow-run") + " -o " +
                               Path("slow-nominal.json"));
  ASSERT_EQ(warned.status, 0) << warned.output;
  EXPECT_THAT(warned.output, AllOf(HasSubstr("warning: the residuals disagree"),
                                   HasSubstr("--estimate-speed-of-sound")));
  const Result fixed = RunApp("--run " + Path("slow-run") + " --estimate-speed-of-sound -o " + Path("slow.json"));
  ASSERT_EQ(fixed.status, 0) << fixed.output;
  const CalibrationDocument doc = ReadDocument(Path("slow.json"));
  const json& c = doc.results.at("speed_of_sound");
  EXPECT_TRUE(c.at("estimated"));
  EXPECT_NEAR(c.at("used_m_s").get<double>(), 1480, 4 * c.at("fitted_sigma_m_s").get<double>() + 0.0005 * 1480);
  const Truth truth = ReadTruth(Path("slow-run"));
  const UltrasoundCalibration estimate = CalibrationOf(doc);
  EXPECT_NEAR(estimate.scale_u_mm, truth.calibration.scale_u_mm, 1e-9);  // lateral: not a matter of sound speed
  const double sigma_v = doc.results.at("pixel_spacing_sigma_mm").at("v");
  EXPECT_GT(sigma_v, 0);
  EXPECT_NEAR(estimate.scale_v_mm, truth.calibration.scale_v_mm, 4 * sigma_v + 0.0005 * truth.calibration.scale_v_mm);
  const double error = ReconstructionErrorRms(estimate, truth.calibration, truth.width, truth.height);
  EXPECT_LT(error, 3 * doc.results.at("predicted_reconstruction_rms_mm").get<double>());
  const double error_nominal = ReconstructionErrorRms(CalibrationOf(ReadDocument(Path("slow-nominal.json"))),
                                                      truth.calibration, truth.width, truth.height);
  EXPECT_GT(error_nominal, 2 * error);
}

TEST_F(CalWedgeApp, APhantomWithParallelFacesIsRefusedByTheSolver) {
  json p = ReadJsonFile((kFixtures / "phantoms/multiwedge-5.json").string());
  p["id"] = "parallel-5";
  // Five flat steps, 3 mm apart: every normal the same.
  for (size_t k = 0; k < p["faces"].size(); ++k) {
    json& f = p["faces"][k];
    const double h = 15 + 3.0 * double(k);
    f["normal"] = {0, 0, 1};
    f["offset"] = h;
    for (json& v : f["polygon"]) v[2] = h;
  }
  WriteText(*dir_ / "parallel-5.json", p.dump(2));
  const Result r = RunApp("--bench wedge-sim --positions 3 --phantom " + Path("parallel-5.json") +
                          " --run-dir " + Path("parallel-run") + " -o " + Path("parallel.json"));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("differential solve refused"), HasSubstr("nothing written")));
  EXPECT_FALSE(fs::exists(Path("parallel.json")));
}

TEST_F(CalWedgeApp, AFrameWithAMissingFaceIsRefusedByNameOrSkipped) {
  const fs::path run = CopyOfGoodRun("blank-run");
  WriteImage((run / "frames/frame-002.png").string(), ImageU8(640, 480, 10));
  const Result r = RunApp("--run " + run.string() + " -o " + Path("blank.json"));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("frame-002"), HasSubstr("REFUSED"), HasSubstr("nothing written"),
                              HasSubstr("move the probe over the phantom")));
  EXPECT_FALSE(fs::exists(Path("blank.json")));
  const Result skipped = RunApp("--run " + run.string() + " --skip-bad -o " + Path("blank.json"));
  EXPECT_EQ(skipped.status, 0) << skipped.output;
  const CalibrationDocument doc = ReadDocument(Path("blank.json"));
  EXPECT_EQ(doc.results.at("frames").size(), 3u);
}

TEST_F(CalWedgeApp, AFrameWithoutPosesIsANamedError) {
  const fs::path run = CopyOfGoodRun("nopose-run");
  json m = ReadJsonFile((run / "manifest.json").string());
  m["frames"][1].erase("tracker");
  WriteText(run / "manifest.json", m.dump(2));
  const Result r = RunApp("--run " + run.string() + " -o " + Path("nopose.json"));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("frame frame-001"), HasSubstr("no tracked pose"), HasSubstr("nothing written")));
  EXPECT_FALSE(fs::exists(Path("nopose.json")));
}

TEST_F(CalWedgeApp, AnUnreadableFrameIsANamedError) {
  const fs::path run = CopyOfGoodRun("corrupt-run");
  WriteText(run / "frames/frame-003.png", "not a png");
  const Result r = RunApp("--run " + run.string() + " -o " + Path("corrupt.json"));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("frame frame-003"), HasSubstr("image cannot be read")));
  EXPECT_FALSE(fs::exists(Path("corrupt.json")));
}

TEST_F(CalWedgeApp, AStageThatStopsAnsweringEndsTheRunWithNothingWritten) {
  const std::string bench =
      Bench("estop", {{"devices", {{"probe_stage", {{"sim", {{"estop_after_steps", 40000}}}}}}}});
  const Result r = RunApp("--bench " + bench + " --positions 4 --run-dir " + Path("estop-run") + " -o " +
                          Path("estop.json"));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("acquisition failed"), HasSubstr("probe_stage"), HasSubstr("--resume"),
                              HasSubstr("nothing written")));
  EXPECT_FALSE(fs::exists(Path("estop.json")));
  const std::string tracker = Bench(
      "mute", {{"wedge", {{"tracker", {{"sim", {{"stop_answering_after", 4}}}}}}}});
  const Result t = RunApp("--bench " + tracker + " --positions 4 --run-dir " + Path("mute-run") + " -o " +
                          Path("mute.json"));
  EXPECT_EQ(t.status, 1) << t.output;
  EXPECT_THAT(t.output, AllOf(HasSubstr("optical_tracker"), HasSubstr("nothing written")));
  EXPECT_FALSE(fs::exists(Path("mute.json")));
}

// A stopped run continues with --resume: here the tracker stopped
// answering after frame 1; resumed, the run ends with the frames (and so
// the calibration) of an uninterrupted one, as the protocol keys its noise
// to the step.
TEST_F(CalWedgeApp, AStoppedRunResumesToTheUninterruptedResult) {
  const std::string mute = Bench("mute2", {{"wedge", {{"tracker", {{"sim", {{"stop_answering_after", 4}}}}}}}});
  ASSERT_EQ(RunApp("--bench " + mute + " --positions 4 --run-dir " + Path("resume-run") + " -o " +
                   Path("resumed.json")).status, 1);
  // The same bench file (its hash is unchanged, so the resume is allowed):
  // a new process has a fresh tracker, which answers its first four
  // requests, the two frames left.
  const Result r = RunApp("--bench " + mute + " --resume --run-dir " + Path("resume-run") + " -o " +
                          Path("resumed.json"));
  ASSERT_EQ(r.status, 0) << r.output;
  const UltrasoundCalibration resumed = CalibrationOf(ReadDocument(Path("resumed.json")));
  const UltrasoundCalibration good = CalibrationOf(ReadDocument(Path("good.json")));
  EXPECT_LT(ReconstructionErrorRms(resumed, good, 640, 480), 1e-9);
  EXPECT_EQ(RunApp("--bench wedge-sim --resume --positions 4 --run-dir " + Path("resume-run") + " -o " +
                   Path("x.json")).status, 2);
  // --resume of a folder without a run (a mistyped --run-dir): named, with
  // what to do; nothing created. A start into a run's folder: the same.
  const Result typo = RunApp("--bench wedge-sim --resume --run-dir " + Path("resume-rn") + " -o " + Path("x.json"));
  EXPECT_EQ(typo.status, 1) << typo.output;
  EXPECT_THAT(typo.output, AllOf(HasSubstr(Path("resume-rn") + ": holds no run to resume"), HasSubstr("start a new run")));
  EXPECT_FALSE(fs::exists(Path("resume-rn")));
  const Result again = RunApp("--bench wedge-sim --positions 4 --run-dir " + Path("resume-run") + " -o " + Path("x.json"));
  EXPECT_EQ(again.status, 1) << again.output;
  EXPECT_THAT(again.output, AllOf(HasSubstr(Path("resume-run") + ": already holds a run"), HasSubstr("resume")));
  EXPECT_FALSE(fs::exists(Path("x.json")));
}

// An output that already holds a calibration is kept, byte for byte, and
// the message names it, --force and the backup it would leave; a folder
// given for the document is named as such. Both before any work (exit 2).
TEST_F(CalWedgeApp, AnExistingDocumentIsKeptUnlessForced) {
  const std::string before = apptest::Slurp(Path("good.json"));
  const Result r = RunApp("--run " + Path("good-run") + " -o " + Path("good.json"));
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("-o " + Path("good.json")), HasSubstr("--force"),
                              HasSubstr("good.json.bak-<UTC time>")));
  EXPECT_THAT(r.output, ::testing::Not(HasSubstr("step 1")));
  EXPECT_EQ(apptest::Slurp(Path("good.json")), before);
  const Result d = RunApp("--run " + Path("good-run") + " -o " + Path("good-run"));
  EXPECT_EQ(d.status, 2) << d.output;
  EXPECT_THAT(d.output, AllOf(HasSubstr(Path("good-run")), HasSubstr("is a directory")));
}

// `cal-wedge ... | head -1`: once the reader is gone, the next progress
// line cannot be written. The tool stops and says so on stderr (not a
// silent death by SIGPIPE), exit 1, and no document appears.
TEST_F(CalWedgeApp, AClosedStdoutStopsTheRunSayingSoWithNothingWritten) {
  const Result r = apptest::RunIntoClosedPipe(kApp.string(), "--run " + Path("good-run") + " -o " + Path("piped.json"),
                                              *dir_);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("cal-wedge: standard output was closed"), HasSubstr("nothing written")));
  EXPECT_FALSE(fs::exists(Path("piped.json")));
}

// Ctrl-C during the acquisition: the run stops at its next frame's
// checkpoint, the tool says where and that the frames are kept, exit 130,
// no document; --resume then completes the same run (all six frames) and
// calibrates.
TEST_F(CalWedgeApp, CtrlCDuringTheAcquisitionKeepsTheFramesForAResume) {
  const std::string args = " --run-dir " + Path("ctrl-c-run") + " -o " + Path("ctrl-c.json");
  const Result r = apptest::RunAndInterrupt(kApp.string(), "--bench wedge-sim --positions 6" + args, *dir_, "acquiring");
  EXPECT_EQ(r.status, 130) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("cal-wedge: interrupted (Ctrl-C) during the acquisition"),
                              HasSubstr("kept in " + Path("ctrl-c-run")), HasSubstr("continue with --resume")));
  EXPECT_FALSE(fs::exists(Path("ctrl-c.json")));
  const Result resumed = RunApp("--bench wedge-sim --resume" + args);
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_THAT(resumed.output, HasSubstr(": 6 frames"));
  EXPECT_EQ(ReadDocument(Path("ctrl-c.json")).kind, DocumentKind::kImageToTransducer);
}

// A typo'd member of the bench file names the file and the member before
// anything moves: exit 1, no run folder, no document.
TEST_F(CalWedgeApp, ABenchFileWithATypoIsNamedBeforeAnythingMoves) {
  const std::string typo = Bench("typo", {{"wedge", {{"tracker", {{"noise", 0.1}}}}}});
  const Result r = RunApp("--bench " + typo + " --positions 4 --run-dir " + Path("typo-run") + " -o " +
                          Path("typo.json"));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr(typo), HasSubstr("/wedge/tracker/noise"), HasSubstr("a typo?"),
                              HasSubstr("nothing written")));
  EXPECT_FALSE(fs::exists(Path("typo-run")));
  EXPECT_FALSE(fs::exists(Path("typo.json")));
}

// A phantom that is neither a file nor a fixture id: named with the file
// looked for and the ids there are, exit 1, nothing written.
TEST_F(CalWedgeApp, AMissingPhantomFixtureListsTheIdsThereAre) {
  const Result r = RunApp("--run " + Path("good-run") + " --phantom multiwedge-6 -o " + Path("nophantom.json"));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("phantom multiwedge-6: neither a file nor a fixtures/phantoms id"),
                              HasSubstr("multiwedge-6.json"), HasSubstr("ids: multiwedge-5"), HasSubstr("nothing written")));
  EXPECT_FALSE(fs::exists(Path("nophantom.json")));
}

}  // namespace
}  // namespace calbench
