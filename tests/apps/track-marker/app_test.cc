// track-marker end to end on short simulated sequences of the volume twin
// at the paper's settings (the x4 probe's 128 x 48 x 160 volumes of
// 0.301 x 0.386 x 0.314 mm, 20 volumes/s; ~20 ms to render each, 10
// volumes a run): the poses against the twin's truth, the injected jump
// flagged, the marker leaving the volume reported as lost with no pose,
// bad volume files named per volume while the run goes on, the report
// page, and the run's own failures.
#include <gtest/gtest.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <Eigen/Core>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "libcal/io/calibration_document.h"
#include "libcal/marker/shape_calibration_document.h"
#include "tests/apps/cal-intrinsics/run_app.h"
#include "tests/libcal/report/report_checks.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using apptest::FreshDir;
using apptest::Slurp;

const std::string kApp = CALBENCH_BINARY_DIR "/apps/track-marker/track-marker";

struct AppRun {
  int status = -1;
  std::string output;
};

AppRun TrackMarker(const std::string& args, const fs::path& dir) {
  const fs::path log = dir / "log.txt";
  const int raw = std::system((kApp + " " + args + " > " + log.string() + " 2>&1").c_str());
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, Slurp(log)};
}

std::vector<json> ReadRows(const fs::path& file) {
  std::vector<json> rows;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) rows.push_back(json::parse(line));
  return rows;
}

Eigen::Vector3d Translation(const json& T) { return Eigen::Vector3d(T[0][3].get<double>(), T[1][3].get<double>(), T[2][3].get<double>()); }
Eigen::Vector3d ZAxis(const json& T) { return Eigen::Vector3d(T[0][2].get<double>(), T[1][2].get<double>(), T[2][2].get<double>()); }

double PositionError(const json& row) {
  return (Translation(row["T_im_M"]) - Translation(row["truth"]["T_im_M"])).norm();
}

// The twin's voxels (0.30-0.39 mm) and its PSF (0.5-0.6 mm FWHM, widening
// with depth) locate a ridge to ~0.1 mm and the shaft's surface echo
// to a similar fraction of a voxel. The pose error of a volume is then t's
// error along the shaft (eps_t x 0.1 mm = 0.06 mm), the axis offset
// (~0.1 mm) and the residual bias of the ridges' echo centroid on the
// sleeve: the twin gives ~0.15 mm RMS. Each pose must be within the
// paper's water-tank mean error, 0.7 mm (Table I), the RMS within half of
// it; the shaft axis within 2 deg (the paper's std phi, psi: 0.015 rad);
// theta within 0.35 rad (the paper's std 0.075 rad is of a calibrated
// marker; the uncalibrated echo centroid biases the ridges by ~0.2 mm,
// eps_theta x 0.2 = 0.15 rad, plus noise). At least half the volumes must
// give a pose: the others say why.
TEST(TrackMarkerApp, TwinPosesAgainstTheTruth) {
  const fs::path dir = FreshDir("track-marker", "twin");
  const AppRun r = TrackMarker("--twin --twin-volumes 10 -o " + (dir / "poses.jsonl").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("volume 9 twin-9:"), std::string::npos) << r.output;  // progress per volume
  const std::vector<json> rows = ReadRows(dir / "poses.jsonl");
  ASSERT_EQ(rows.size(), 10u);
  int posed = 0;
  double sum2 = 0;
  for (const json& row : rows) {
    SCOPED_TRACE(row.dump());
    ASSERT_TRUE(row.contains("truth"));
    EXPECT_TRUE(row["truth"]["marker_in_view"].get<bool>());
    if (row["T_im_M"].is_null()) {
      EXPECT_NE(row["status"], "ok");
      EXPECT_FALSE(row["detail"].get<std::string>().empty());
      continue;
    }
    ++posed;
    const double e = PositionError(row);
    sum2 += e * e;
    EXPECT_LT(e, 0.7);
    const double axis = std::acos(std::min(1.0, ZAxis(row["T_im_M"]).dot(ZAxis(row["truth"]["T_im_M"]))));
    EXPECT_LT(axis, 2 * M_PI / 180);
    const double dtheta = std::remainder(row["theta_rad"].get<double>() - row["truth"]["theta_rad"].get<double>(), 2 * M_PI);
    EXPECT_LT(std::abs(dtheta), 0.35);
    EXPECT_TRUE(row["status"] == "ok" || row["status"] == "jump");
    EXPECT_TRUE(row.contains("tentative"));
  }
  EXPECT_GE(posed, 5);
  EXPECT_LT(std::sqrt(sum2 / std::max(1, posed)), 0.35);
  EXPECT_EQ(rows[0]["filter"], "initialised");
  EXPECT_TRUE(rows[0]["tentative"].get<bool>());
}

// The origin's error toward the apex (along the truth's y_A: perpendicular
// to the shaft, in the plane of the shaft and the apex), mean over the
// posed volumes of a run.
double MeanErrorTowardApex(const std::vector<json>& rows, int* posed) {
  double sum = 0;
  *posed = 0;
  for (const json& row : rows) {
    if (row["T_im_M"].is_null()) continue;
    const Eigen::Vector3d p = Translation(row["truth"]["T_im_M"]), z = ZAxis(row["truth"]["T_im_M"]);
    const Eigen::Vector3d to_apex = (-p - (-p).dot(z) * z).normalized();  // the twin's apex is im's origin
    sum += (Translation(row["T_im_M"]) - p).dot(to_apex);
    ++*posed;
  }
  return *posed ? sum / *posed : 0;
}

// The surface radius (default 1.5 mm, the steel shaft's): the detection
// moves the axis to lie that far below the surface echo's peak line, so the
// same volumes tracked with the sleeve's 1.7 mm put the origin 0.2 mm
// further from the apex (0.03 mm allowed: the refined frame's direction
// differs from the truth's by 0.2-0.4 deg, and a radial shift is measured
// along the truth's y_A). On the twin the peak line lies between the steel
// (echo 0.5 through the sleeve) and the sleeve surface (0.2), which the
// 0.6 mm axial PSF does not separate: at 1.6 mm, so the default leaves the
// origin 0.1 mm toward the apex and 1.7 mm leaves it 0.1 mm away (neither
// is 0 on this twin; the tolerance, 0.15 mm, is half the spread).
TEST(TrackMarkerApp, SurfaceRadiusPlacesTheAxisUnderTheEchoPeak) {
  const fs::path dir = FreshDir("track-marker", "radius");
  const AppRun steel = TrackMarker("--twin --twin-volumes 8 -o " + (dir / "steel.jsonl").string(), dir);
  ASSERT_EQ(steel.status, 0) << steel.output;
  const AppRun sleeve =
      TrackMarker("--twin --twin-volumes 8 --surface-radius 1.7 -o " + (dir / "sleeve.jsonl").string(), dir);
  ASSERT_EQ(sleeve.status, 0) << sleeve.output;
  int posed_steel = 0, posed_sleeve = 0;
  const double e_steel = MeanErrorTowardApex(ReadRows(dir / "steel.jsonl"), &posed_steel);
  const double e_sleeve = MeanErrorTowardApex(ReadRows(dir / "sleeve.jsonl"), &posed_sleeve);
  ASSERT_GE(posed_steel, 4);
  ASSERT_GE(posed_sleeve, 4);
  EXPECT_NEAR(e_steel - e_sleeve, 0.2, 0.03);
  EXPECT_LT(std::abs(e_steel), 0.15);
  EXPECT_LT(std::abs(e_sleeve), 0.15);
}

// A 5 mm lateral jump at volume 5 (the innovation gate is ~3 mm): the
// filter re-initialises and the row says so. No confirmed "ok" pose is off
// the truth by more than the tolerance above: right after the
// re-initialisation the gate is wide and a ridge combination one spacing
// off can pass once, so those rows are flagged tentative.
TEST(TrackMarkerApp, InjectedJumpIsFlagged) {
  const fs::path dir = FreshDir("track-marker", "jump");
  const AppRun r = TrackMarker("--twin --twin-volumes 10 --twin-jump-at 5 -o " + (dir / "poses.jsonl").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  const std::vector<json> rows = ReadRows(dir / "poses.jsonl");
  ASSERT_EQ(rows.size(), 10u);
  int jumps = 0;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const json& row = rows[k];
    if (row["status"] == "jump") {
      EXPECT_GE(k, 5u) << "a jump before the injected one: " << row.dump();
      EXPECT_EQ(row["filter"], "reinitialised");
      EXPECT_GT(row["mahalanobis2"].get<double>(), 33.1);
      ++jumps;
    }
    if (row["status"] == "ok" && !row["tentative"].get<bool>()) {
      EXPECT_LT(PositionError(row), 0.7) << row.dump();
    }
  }
  EXPECT_GE(jumps, 1) << r.output;
}

// The marker pushed along the shaft past the volume's far side from volume
// 4 on (the shaft still crosses the volume): each row says why it has no
// pose, and after lost_after (5) such volumes the track is lost. Over 20
// volumes speckle on the bare shaft can fit an n = 3 shape once and start a
// new track: such a pose is flagged tentative, and none is ever confirmed.
TEST(TrackMarkerApp, MarkerOutOfTheVolumeIsLostNeverAWrongPose) {
  const fs::path dir = FreshDir("track-marker", "exit");
  const AppRun r = TrackMarker("--twin --twin-volumes 20 --twin-exit-at 4 -o " + (dir / "poses.jsonl").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  const std::vector<json> rows = ReadRows(dir / "poses.jsonl");
  ASSERT_EQ(rows.size(), 20u);
  for (std::size_t k = 4; k < rows.size(); ++k) {
    SCOPED_TRACE(rows[k].dump());
    EXPECT_FALSE(rows[k]["truth"]["marker_in_view"].get<bool>());
    if (rows[k]["T_im_M"].is_null()) {
      EXPECT_FALSE(rows[k]["detail"].get<std::string>().empty());
    } else {
      EXPECT_TRUE(rows[k]["tentative"].get<bool>());
    }
  }
  EXPECT_TRUE(rows[9]["lost"].get<bool>());
  EXPECT_EQ(rows[9]["filter"], "lost");
  EXPECT_NE(r.output.find("track lost"), std::string::npos) << r.output;
}

// Files: the twin's volumes saved as .mha, then a folder with a volume of
// another size, one of another spacing, an empty (no shaft) one and a
// corrupt file among them: each is a named row, the others are tracked,
// exit 0; CSV output.
TEST(TrackMarkerApp, BadVolumeFilesAreNamedAndTheRunGoesOn) {
  const fs::path dir = FreshDir("track-marker", "files");
  const fs::path volumes = dir / "volumes";
  fs::create_directories(volumes);
  AppRun r = TrackMarker("--twin --twin-volumes 6 --twin-save " + volumes.string() + " -o " + (dir / "twin.jsonl").string(),
                      dir);
  ASSERT_EQ(r.status, 0) << r.output;
  ASSERT_TRUE(fs::exists(volumes / "volume-0005.mha"));
  const std::string header = "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n";
  auto write = [&](const std::string& name, const std::string& dims, const std::string& spacing, std::size_t bytes,
                   char fill) {
    std::ofstream out(volumes / name, std::ios::binary);
    out << header << "DimSize = " << dims << "\nElementSpacing = " << spacing
        << "\nOffset = -19.1135 -9.071 0\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n"
        << std::string(bytes, fill);
  };
  write("volume-0002a-small.mha", "64 48 160", "0.301 0.386 0.314", 64 * 48 * 160, 0);
  write("volume-0002b-spacing.mha", "128 48 160", "0.301 0.386 0.4", 128 * 48 * 160, 0);
  write("volume-0003a-empty.mha", "128 48 160", "0.301 0.386 0.314", 128 * 48 * 160, 10);
  write("volume-0003b-truncated.mha", "128 48 160", "0.301 0.386 0.314", 1000, 0);
  r = TrackMarker("--volumes " + volumes.string() + " --probe x4-volume -o " + (dir / "poses.csv").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string csv = Slurp(dir / "poses.csv");
  std::istringstream lines(csv);
  std::string line;
  std::getline(lines, line);
  EXPECT_EQ(line.rfind("index,source,time_s,status,filter,lost,tentative,x_mm", 0), 0u) << line;
  std::vector<std::string> rows;
  while (std::getline(lines, line)) rows.push_back(line);
  ASSERT_EQ(rows.size(), 10u) << csv;
  auto row_of = [&](const std::string& name) {
    for (const std::string& row : rows)
      if (row.find(name) != std::string::npos) return row;
    return std::string();
  };
  EXPECT_NE(row_of("volume-0002a-small.mha").find(",wrong_size,"), std::string::npos) << csv;
  EXPECT_NE(row_of("volume-0002a-small.mha").find("64 x 48 x 160 voxels"), std::string::npos) << csv;
  EXPECT_NE(row_of("volume-0002b-spacing.mha").find(",wrong_spacing,"), std::string::npos) << csv;
  EXPECT_NE(row_of("volume-0003a-empty.mha").find(",no_shaft,"), std::string::npos) << csv;
  EXPECT_NE(row_of("volume-0003b-truncated.mha").find(",unreadable,"), std::string::npos) << csv;
  int ok = 0;
  for (const std::string& row : rows) ok += row.find(",ok,") != std::string::npos ? 1 : 0;
  EXPECT_GE(ok, 3) << csv;  // the twin's own volumes are tracked as in the run above
  EXPECT_NE(r.output.find("volume-0003b-truncated.mha"), std::string::npos) << r.output;
}

// The report page: the slice with the ridges and the axis (Fig. 17b) and
// theta, t over time are drawn, not blank.
TEST(TrackMarkerApp, ReportPage) {
  const fs::path dir = FreshDir("track-marker", "report");
  const AppRun r = TrackMarker("--twin --twin-volumes 6 --twin-jump-at 4 -o " + (dir / "poses.jsonl").string() +
                                " --report " + (dir / "report").string(),
                            dir);
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string html = Slurp(dir / "report/index.html");
  EXPECT_NE(html.find("Fig. 17b"), std::string::npos);
  EXPECT_NE(html.find("position RMS"), std::string::npos);
  for (const char* png : {"slice.png", "theta.png", "t.png", "position.png"}) reporttest::ExpectDrawnFigure(dir / "report" / png);
}

// Failures of the run itself: exit 1 (nothing to track, a bad shape), 2
// (usage), each naming the input; an existing output is not replaced
// without --force.
TEST(TrackMarkerApp, RunFailuresAreNamed) {
  const fs::path dir = FreshDir("track-marker", "failures");
  AppRun r = TrackMarker("--volumes " + (dir / "nothing-here").string() + " -o " + (dir / "p.jsonl").string(), dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("nothing-here: no such file or folder"), std::string::npos) << r.output;
  r = TrackMarker("--twin --shape no-such-marker -o " + (dir / "p.jsonl").string(), dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("no-such-marker"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ids: stoll2012-eq3, stoll2012-example1, stoll2012-example2"), std::string::npos) << r.output;
  r = TrackMarker("-o " + (dir / "p.jsonl").string(), dir);
  EXPECT_EQ(r.status, 2) << r.output;
  std::ofstream(dir / "exists.jsonl") << "keep\n";
  r = TrackMarker("--twin --twin-volumes 1 -o " + (dir / "exists.jsonl").string(), dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--force"), std::string::npos) << r.output;
  EXPECT_EQ(Slurp(dir / "exists.jsonl"), "keep\n");
  EXPECT_FALSE(fs::exists(dir / "p.jsonl"));
  r = TrackMarker("--twin --twin-volumes 1 -o " + dir.string(), dir);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(dir.string() + ": is a directory"), std::string::npos) << r.output;
}

// Ctrl-C during the run (after the first volume of 40): the tool stops
// before the next volume, names where it stopped, exit 130, and writes no
// output (a partial track never passes for a whole one).
TEST(TrackMarkerApp, CtrlCStopsBeforeTheNextVolumeWritingNothing) {
  const fs::path dir = FreshDir("track-marker", "ctrl-c");
  const apptest::AppResult r = apptest::RunAndInterrupt(
      kApp, "--twin --twin-volumes 40 -o " + (dir / "p.jsonl").string(), dir, "volume 0 twin-0");
  EXPECT_EQ(r.status, 130) << r.output;
  EXPECT_NE(r.output.find("track-marker: interrupted (Ctrl-C) at volume "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("p.jsonl not written"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("volume 39 "), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "p.jsonl"));
}

// `track-marker ... | head -1`: once the reader is gone the tool stops at
// the next progress line and says so on stderr (not a silent death by
// SIGPIPE), exit 1, with no output file.
TEST(TrackMarkerApp, AClosedStdoutStopsTheRunSayingSo) {
  const fs::path dir = FreshDir("track-marker", "closed-stdout");
  const apptest::AppResult r =
      apptest::RunIntoClosedPipe(kApp, "--twin --twin-volumes 2 -o " + (dir / "p.jsonl").string(), dir);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("track-marker: standard output was closed"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "p.jsonl"));
}


// --calibration: a marker-shape document whose corrections are zero gives
// the nominal run's theta and t exactly (the corrected solve reduces to the
// nominal one); one whose corrections shift every ridge by 0.2 sin(theta)
// (plus a differential part) moves t by that shift; the run names the
// document.
void WriteCalibration(const fs::path& file, double amplitude) {
  const MarkerShape nominal =
      ReadMarkerShapeFile(std::string(CALBENCH_FIXTURES_DIR) + "/markers/stoll2012-example2.json");
  std::vector<LocationCorrection> corrections;
  const MarkerLocation where[5] = {{-10, 25, 0.5}, {10, 25, 0.5}, {0, 35, 0.8}, {0, 30, 1.0}, {-5, 40, 0.2}};
  for (int m = 0; m < 5; ++m) {
    LocationCorrection c;
    c.where = where[m];
    for (int i = 0; i < 3; ++i) c.ridges.push_back(RidgeCurve{{0}, {amplitude * (i - 1)}, {amplitude}});
    c.theta_error = RidgeCurve{{0}, {}, {}};
    c.t_error = RidgeCurve{{0}, {}, {}};
    corrections.push_back(c);
  }
  Provenance p;
  p.tool = "track_marker_app_test";
  p.tool_version = "0";
  p.git_hash = "unknown";
  p.utc_time = "2026-12-15T05:00:00Z";
  p.operator_name = "test";
  p.host = "test";
  WriteDocument(file, ShapeCalibrationToDocument(ShapeCalibration(nominal, corrections, 40), p));
}

TEST(TrackMarkerApp, CalibrationDocumentIsUsed) {
  const fs::path dir = FreshDir("track-marker", "calibration");
  WriteCalibration(dir / "zero.json", 0);
  WriteCalibration(dir / "shifted.json", 0.2);
  const std::string twin = "--twin --twin-volumes 4 -o ";
  ASSERT_EQ(TrackMarker(twin + (dir / "nominal.jsonl").string(), dir).status, 0);
  AppRun r = TrackMarker(twin + (dir / "zero.jsonl").string() + " --calibration " + (dir / "zero.json").string(), dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("zero.json: shape stoll2012-example2 corrected at 5 locations"), std::string::npos) << r.output;
  ASSERT_EQ(TrackMarker(twin + (dir / "shifted.jsonl").string() + " --calibration " + (dir / "shifted.json").string(), dir)
                .status,
            0);
  const std::vector<json> nominal = ReadRows(dir / "nominal.jsonl"), zero = ReadRows(dir / "zero.jsonl"),
                          shifted = ReadRows(dir / "shifted.jsonl");
  ASSERT_EQ(nominal.size(), 4u);
  int compared = 0;
  for (std::size_t k = 0; k < nominal.size(); ++k) {
    if (nominal[k]["measured"].is_null()) continue;
    ASSERT_FALSE(zero[k]["measured"].is_null());
    EXPECT_NEAR(zero[k]["measured"]["theta_rad"].get<double>(), nominal[k]["measured"]["theta_rad"].get<double>(), 1e-9);
    EXPECT_NEAR(zero[k]["measured"]["t_mm"].get<double>(), nominal[k]["measured"]["t_mm"].get<double>(), 1e-9);
    if (!shifted[k]["measured"].is_null()) {
      // l - c(theta) = f(theta) + t: the corrections' common part 0.2 sin(theta) moves t by -0.2 sin(theta)
      // (plus mean(f') times the small change of theta).
      const double theta = shifted[k]["measured"]["theta_rad"].get<double>();
      const double dt = shifted[k]["measured"]["t_mm"].get<double>() - nominal[k]["measured"]["t_mm"].get<double>();
      EXPECT_NEAR(dt, -0.2 * std::sin(theta), 0.05) << k;
    }
    ++compared;
  }
  EXPECT_GE(compared, 2);
}

}  // namespace
}  // namespace calbench
