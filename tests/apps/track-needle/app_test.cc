// track-needle end to end: calibration documents in, the needle line in
// camera, transducer and ultrasound-image coordinates out (checked against
// the synthetic truth), every missing or mismatched calibration refused
// with its reason, the report pages drawn, and the sensitivity study's CSV.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>

#include "apps/track-needle/frames.h"
#include "libcal/camera/opencv_api.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/provenance.h"
#include "libcal/needle/needle_pose.h"
#include "libcal/report/figures.h"
#include "tests/apps/cal-intrinsics/run_app.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;

const fs::path kApp = fs::path(CALBENCH_BINARY_DIR) / "apps/track-needle/track-needle";

using Result = apptest::AppResult;

Result RunApp(const std::string& args) { return apptest::RunPiped(kApp.string(), args); }

// The first record of a JSON-lines log.
nlohmann::json FirstLogRecord(const fs::path& log) {
  std::ifstream in(log);
  std::string line;
  EXPECT_TRUE(std::getline(in, line)) << log;
  return nlohmann::json::parse(line.empty() ? "{}" : line);
}

Eigen::Vector3d Vec3(const nlohmann::json& a) {
  return {a[0].get<double>(), a[1].get<double>(), a[2].get<double>()};
}

Provenance TestProvenance() {
  ProvenanceRequest req;
  req.tool = "track-needle-test";
  return MakeProvenance(req);
}

CameraRecord CameraOf(const LensModel& lens) {
  return {"camera", "camera", lens.name(), lens.intrinsics(), {lens.imager().width, lens.imager().height},
          std::nullopt, 0.1};
}

// The camera 20 mm beside and 10 mm above the transducer origin, turned a
// little; the ultrasound image 5 mm below the transducer face, rotated.
const RigidTransform kT_camera_transducer = RigidTransform::FromRotationVector({0.05, -0.6, 0.02}, {20, -10, 35});
const RigidTransform kT_transducer_image = RigidTransform::FromRotationVector({0.01, 0.02, -0.03}, {-19, 5, 2});
constexpr double kSpacingU = 0.1, kSpacingV = 0.08;

void WriteIntrinsics(const fs::path& file, const LensModel& lens) {
  CalibrationDocument doc;
  doc.kind = DocumentKind::kCameraIntrinsics;
  doc.frames = {{"camera", "test camera"}};
  doc.cameras.push_back(CameraOf(lens));
  doc.provenance = TestProvenance();
  WriteDocument(file, doc);
}

void WriteCameraToTransducer(const fs::path& file, const LensModel& lens) {
  CalibrationDocument doc;
  doc.kind = DocumentKind::kCameraToTransducer;
  doc.frames = {{"camera", "test camera"}, {"transducer", "test transducer"}};
  doc.transforms.push_back({"T_camera_transducer", "camera", "transducer", kT_camera_transducer, std::nullopt});
  doc.cameras.push_back(CameraOf(lens));
  doc.provenance = TestProvenance();
  WriteDocument(file, doc);
}

void WriteImageToTransducer(const fs::path& file) {
  CalibrationDocument doc;
  doc.kind = DocumentKind::kImageToTransducer;
  doc.frames = {{"image", "test B-mode image"}, {"transducer", "test transducer"}};
  doc.transforms.push_back({"T_transducer_image", "transducer", "image", kT_transducer_image, std::nullopt});
  doc.results = {{"pixel_spacing_mm", {{"u", kSpacingU}, {"v", kSpacingV}}}};
  doc.provenance = TestProvenance();
  WriteDocument(file, doc);
}

// A needle in the camera frame crossing the ultrasound image plane.
struct Truth {
  Eigen::Vector3d P1, U;
  Eigen::Vector3d intersection_image;
};

Truth MakeTruth() {
  const RigidTransform T_camera_image = kT_camera_transducer * kT_transducer_image;
  const Eigen::Vector3d target(3, 25, 0);  // image frame, mm
  const Eigen::Vector3d into_tissue = Eigen::Vector3d(0.1, 0.7, -0.7).normalized();
  // The first edge 45 mm back along the needle; U points from it away from the tip.
  const Eigen::Vector3d P1_image = target - 45 * into_tissue;
  return {T_camera_image * P1_image, -(T_camera_image.rotation() * into_tissue), target};
}

class TrackNeedleApp : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("track-needle-test-" + std::to_string(getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const LensModel lens = NeedlePaperCamera();
    WriteIntrinsics(*dir_ / "camera.json", lens);
    WriteCameraToTransducer(*dir_ / "c2t.json", lens);
    WriteImageToTransducer(*dir_ / "i2t.json");
    std::vector<double> other = lens.intrinsics();
    other[0] += 40;  // another camera: fx 40 px off
    WriteIntrinsics(*dir_ / "other-camera.json", LensModel(lens.name(), other, lens.imager()));
    WriteIntrinsics(*dir_ / "small-camera.json", LensModel(lens.name(), lens.intrinsics(), {640, 480}));
    // Edge points of the true needle, 4 edges 10 mm apart, seen where they
    // are: on the surface of the 1.3 mm needle (the app's default), on the
    // generator nearest the camera, 0.65 mm in front of the axis.
    const Truth t = MakeTruth();
    const Eigen::Vector3d across = -t.P1 - (-t.P1).dot(t.U) * t.U;
    const Eigen::Vector3d surface = 0.65 * across.normalized();
    std::ofstream csv(*dir_ / "points.csv");
    csv << "frame,u,v\n";
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d q = lens.Project(t.P1 + 10.0 * k * t.U + surface);
      csv << "f0," << std::setprecision(17) << q.x() << "," << q.y() << "\n";
    }
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string Calibration(const std::string& camera = "camera.json", const std::string& c2t = "c2t.json") {
    return "--camera " + (*dir_ / camera).string() + " --camera-to-transducer " + (*dir_ / c2t).string() +
           " --image-to-transducer " + (*dir_ / "i2t.json").string();
  }
  static fs::path* dir_;
};
fs::path* TrackNeedleApp::dir_ = nullptr;

// Noiseless points: the logged lines are the truth to the closed form's
// exactness through the distorting lens (1e-6 mm here at ~100 mm, mrcal's
// unprojection and 17-digit CSV), in all three frames.
TEST_F(TrackNeedleApp, PointsGiveTheTrueLineInEveryFrame) {
  const fs::path log = *dir_ / "points.jsonl";
  const Result r = RunApp(Calibration() + " --points " + (*dir_ / "points.csv").string() + " --tip-to-first-edge 20 --log " +
                          log.string() + " --force");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("libcalbench_tracker.so"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("meets the ultrasound image at"), std::string::npos) << r.output;
  const nlohmann::json j = FirstLogRecord(log);
  const std::string line = j.dump();
  ASSERT_TRUE(j.value("found", false)) << line;
  const Truth t = MakeTruth();
  EXPECT_LT((Vec3(j["camera"]["point"]) - t.P1).norm(), 1e-6);
  EXPECT_LT((Vec3(j["camera"]["direction"]) - t.U).norm(), 1e-8);
  EXPECT_LT((Vec3(j["tip_camera"]) - (t.P1 - 20 * t.U)).norm(), 1e-6);
  const RigidTransform T_transducer_camera = kT_camera_transducer.inverse();
  EXPECT_LT((Vec3(j["transducer"]["point"]) - T_transducer_camera * t.P1).norm(), 1e-6);
  const Eigen::Vector3d x = Vec3(j["intersection_mm"]);
  EXPECT_LT((x - t.intersection_image).norm(), 1e-6);
  EXPECT_NEAR(j["intersection_px"][0].get<double>(), t.intersection_image.x() / kSpacingU, 1e-4);
  EXPECT_NEAR(j["intersection_px"][1].get<double>(), t.intersection_image.y() / kSpacingV, 1e-4);
}

// --refine on noiseless points keeps the exact line and logs the 6 x 6
// covariance of (P_1, U), positive on P_1's diagonal.
TEST_F(TrackNeedleApp, RefinementLogsTheCovariance) {
  const fs::path log = *dir_ / "refined.jsonl";
  const Result r = RunApp(Calibration() + " --points " + (*dir_ / "points.csv").string() + " --refine --log " +
                          log.string() + " --force");
  ASSERT_EQ(r.status, 0) << r.output;
  const nlohmann::json j = FirstLogRecord(log);
  EXPECT_TRUE(j.value("refined", false)) << j.dump();
  EXPECT_LT((Vec3(j["camera"]["point"]) - MakeTruth().P1).norm(), 1e-5) << j.dump();
  ASSERT_EQ(j["covariance_P1_U_camera"].size(), 6u) << j.dump();
  for (int i = 0; i < 3; ++i) EXPECT_GT(j["covariance_P1_U_camera"][i][i].get<double>(), 0) << j.dump();
}

TEST_F(TrackNeedleApp, CsvLogHasOneRowPerFrame) {
  const fs::path log = *dir_ / "points.csv.log.csv";
  const Result r = RunApp(Calibration() + " --points " + (*dir_ / "points.csv").string() + " --log " + log.string() +
                          " --force");
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(log);
  std::string header, row, extra;
  ASSERT_TRUE(std::getline(in, header));
  ASSERT_TRUE(std::getline(in, row));
  EXPECT_FALSE(std::getline(in, extra));
  EXPECT_EQ(std::count(header.begin(), header.end(), ','), std::count(row.begin(), row.end(), ',')) << row;
  EXPECT_EQ(row.rfind("\"f0\",1,4,", 0), 0u) << row;
}

TEST_F(TrackNeedleApp, MissingOrMismatchedCalibrationIsRefusedWithTheReason) {
  const std::string points = " --points " + (*dir_ / "points.csv").string();
  Result r = RunApp(Calibration("absent.json") + points);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("calibration refused"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("absent.json"), std::string::npos) << r.output;

  r = RunApp(Calibration("camera.json", "i2t.json") + points);  // wrong kind
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("image-to-transducer document; give the camera-to-transducer"), std::string::npos)
      << r.output;

  r = RunApp(Calibration("other-camera.json") + points);  // the c2t was made with another camera
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("wrong camera"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("other intrinsics"), std::string::npos) << r.output;

  r = RunApp(Calibration("small-camera.json") + points);  // 640x480 intrinsics vs 1288x964 c2t
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("1288x964 camera"), std::string::npos) << r.output;

  r = RunApp("--camera " + (*dir_ / "camera.json").string() + points);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("no camera-to-transducer calibration given"), std::string::npos) << r.output;

  // An image of the wrong size.
  WriteImage((*dir_ / "small.png").string(), ImageU8(640, 480, 100));
  r = RunApp(Calibration() + " " + (*dir_ / "small.png").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("small.png: is 640x480 but the camera is calibrated at 1288x964"), std::string::npos)
      << r.output;
}

TEST_F(TrackNeedleApp, DegeneratePointsAreReportedPerFrame) {
  std::ofstream csv(*dir_ / "two.csv");
  csv << "a,600,500\na,700,500\n";
  csv.close();
  const Result r = RunApp(Calibration() + " --points " + (*dir_ / "two.csv").string());
  EXPECT_EQ(r.status, 3) << r.output;  // no frame with a needle
  EXPECT_NE(r.output.find("too-few-points"), std::string::npos) << r.output;
}

// The capture path (rigs/camera CaptureCamera, here its image-sequence
// backend): frames of the wrong size are refused; frames of the right size
// without a needle are "no needle", exit 3, never a needle.
TEST_F(TrackNeedleApp, DeviceFramesAreCheckedAndTracked) {
  WriteImage((*dir_ / "small00.png").string(), ImageU8(640, 480, 90));
  Result r = RunApp(Calibration() + " --backend image_sequence --device " + (*dir_ / "small%02d.png").string());
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("is 640x480 but the camera is calibrated at 1288x964"), std::string::npos) << r.output;

  ImageU8 plain(1288, 964, 0);
  for (int y = 0; y < plain.height; ++y)
    for (int x = 0; x < plain.width; ++x) plain.at(x, y) = static_cast<std::uint8_t>(60 + (x / 97 + y / 83) % 3 * 20);
  WriteImage((*dir_ / "plain00.png").string(), plain);
  WriteImage((*dir_ / "plain01.png").string(), plain);
  r = RunApp(Calibration() + " --backend image_sequence --frames 2 --device " + (*dir_ / "plain%02d.png").string());
  EXPECT_EQ(r.status, 3) << r.output;
  EXPECT_NE(r.output.find("0 of 2 frame(s) with a needle"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("no needle"), std::string::npos) << r.output;
}

// --sensitivity with the user's camera: only the intrinsics are read (no
// transducer calibration needed), and the study runs through that lens.
TEST_F(TrackNeedleApp, SensitivityUsesTheGivenCamera) {
  Result r = RunApp("--sensitivity --trials 5 --camera " + (*dir_ / "camera.json").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("camera LENSMODEL_OPENCV5"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("calibration-beta,50,"), std::string::npos) << r.output;
  r = RunApp("--sensitivity --trials 5 --camera " + (*dir_ / "absent.json").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("absent.json"), std::string::npos) << r.output;
}

// A drawn figure: a PNG of the given size with more than one grey level.
void ExpectFigure(const fs::path& png) {
  ASSERT_TRUE(fs::exists(png)) << png;
  const report::PngSummary s = report::InspectPng(png);
  EXPECT_GT(s.width, 300) << png;
  EXPECT_GT(s.height, 200) << png;
  EXPECT_GT(s.grey_variance, 400) << png;
  EXPECT_GT(s.coloured, 0.001) << png;  // the data drawn in colour, not only axes
}

// One simulated frame (the ray-traced banded needle over clutter, the
// paper's camera): extracted, posed and drawn. The extraction's own
// accuracy is tested with it (needleimage); here the chain from pixels to
// the line: the direction within 2 deg and the line within 2 mm of the
// true axis at the edges (the edge points' ~0.5 px error is ~0.1 mm at
// 40 mm, magnified along the line by the 3-7 point lever).
TEST_F(TrackNeedleApp, SimulatedFrameIsTrackedAndDrawn) {
  const track_needle::SimulatedTruth truth = track_needle::SimulatedFrameTruth(NeedlePaperCamera(), 0, 1);
  ASSERT_GE(truth.visible_edges_px.size(), 3u);
  const fs::path log = *dir_ / "sim.jsonl", report = *dir_ / "sim-report";
  // The user's knowledge of the mounting: which way the tip enters the image.
  const Eigen::Vector2d towards_tip = truth.visible_edges_px[0] - truth.visible_edges_px[1];
  std::ostringstream args;
  args << " --tip-to-first-edge " << truth.first_visible_edge_mm << " --tip-towards " << towards_tip.x() << " "
       << towards_tip.y();
  const Result r = RunApp(Calibration() + " --simulate 1 --seed 1" + args.str() + " --log " +
                          log.string() + " --report " + report.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const nlohmann::json j = FirstLogRecord(log);
  const std::string line = j.dump();
  ASSERT_TRUE(j.value("found", false)) << line;
  const Eigen::Vector3d U = Vec3(j["camera"]["direction"]);
  const Eigen::Vector3d P = Vec3(j["camera"]["point"]);
  const Eigen::Vector3d U_true = truth.direction_camera;  // tip towards the hub, as U
  EXPECT_LT(std::acos(std::min(1.0, U.dot(U_true))) * 180 / M_PI, 2.0) << line;
  const Eigen::Vector3d w = P - truth.tip_camera;
  EXPECT_LT((w - w.dot(U_true) * U_true).norm(), 2.0) << line;
  EXPECT_LT((Vec3(j["tip_camera"]) - truth.tip_camera).norm(), 4.0) << line;
  ASSERT_TRUE(fs::exists(report / "index.html"));
  ExpectFigure(report / "frame0-edges.png");
  ExpectFigure(report / "frame0-ultrasound.png");
}

TEST_F(TrackNeedleApp, SensitivityWritesTheCurvesAndTheirPlots) {
  const fs::path out = *dir_ / "sensitivity";
  const Result r = RunApp("--sensitivity --trials 40 --seed 3 --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(out / "sensitivity.csv");
  std::string line;
  std::map<std::string, int> counts;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(line, "scenario,value,rms_error_mm,mean_error_mm,trials,failures");
  while (std::getline(in, line)) ++counts[line.substr(0, line.find(','))];
  EXPECT_EQ(counts["depth"], 5);
  EXPECT_EQ(counts["tilt"], 6);
  EXPECT_EQ(counts["yaw"], 5);
  EXPECT_EQ(counts["points"], 5);
  for (const char* s : {"calibration-alpha", "calibration-beta", "calibration-gamma"}) EXPECT_EQ(counts[s], 5) << s;
  for (const char* png : {"depth.png", "tilt.png", "yaw.png", "points.png", "calibration.png"}) {
    ExpectFigure(out / "report" / png);
  }
}

// --sweep prints the README's sensitivity tables: the tilt curve under each
// reading (6 rows each, a summary line naming the least), and refuses to run
// without --sensitivity. The numbers themselves are tested in
// tests/libcal/needle/sensitivity_test.cc.
TEST_F(TrackNeedleApp, SensitivitySweepPrintsTheReadingsTable) {
  Result r = RunApp("--sensitivity --trials 20 --sweep readings");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* reading : {"fixed-fitted", "fixed-40mm", "following", "markings-pivot"}) {
    int rows = 0;
    for (size_t at = r.output.find(std::string("\n") + reading + ",tilt,"); at != std::string::npos;
         at = r.output.find(std::string("\n") + reading + ",tilt,", at + 1)) {
      ++rows;
    }
    EXPECT_EQ(rows, 6) << reading << "\n" << r.output;
    EXPECT_NE(r.output.find(std::string("# ") + reading + ": least intersection error at "), std::string::npos)
        << reading;
  }
  r = RunApp("--sweep readings");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--sensitivity"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace calbench
