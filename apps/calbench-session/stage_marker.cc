// Stage: marker shape calibration (issues 12 and 13; Stoll, Ren, Dupont
// 2012, Section IV-B): cal-marker records the paper's 15 calibration
// locations and the bench's held-out locations on a seeded copy of the
// marker bench measured in VOLUMES (marker-volume-sim: robot + roll axis +
// the marker twin's true shape imaged by the volume twin with the probe and
// imaging of the robot-chain bench, the ridges found by the marker
// tracker's segmentation and ridge detection, each turn tracked), and fits
// the marker-shape document the robot-chain stage tracks with. So the
// document corrects what the tracker sees in those volumes (the
// manufacturing error and the imaging's own shift of the ridges), not the
// ridge-level twin's analytic shift.
//
// Measured at the held-out locations against the twin's truth (the encoder's
// roll, the robot's placement):
// - the corrected shape's RMS theta error against the nominal shape's
//   (never worse) and against the
//   marker's TRUE shape solving the same frames (what knowing the shape
//   exactly would give with this tracker's ridge error: the calibration
//   must get within 10 % of it; it may do better, as it also corrects the
//   imaging's shift, which the true shape does not know);
// - the corrected RMS theta and t errors within 2x the noise floor
//   eps delta l of eqs. (20)-(21) for the ridge noise the bench states
//   (the tracker's per-frame ridge error in these volumes);
// - the share of held-out frames the tracker measured in full.
// Each location's shaft offset is its own unknown (cal-marker's default):
// --shared-shaft-offset did not measurably change the robot chain's
// T_robot_image errors over 12 speckle draws (README).
#include <cmath>
#include <cstdio>
#include <numbers>

#include "apps/cal-marker/calibrate.h"
#include "apps/calbench-session/seeds.h"
#include "apps/calbench-session/session.h"
#include "apps/calbench-session/tools.h"
#include "libcal/io/calibration_document.h"
#include "libcal/marker/pose_solve.h"
#include "libcal/marker/ridge_recording.h"
#include "libcal/marker/shape_calibration_document.h"
#include "rigs/protocol/marker_protocol.h"

namespace calbench::session {
namespace {

// The bench the stage records on (fixtures/benches/<id>.json); the
// robot-chain stage checks its marker and imaging against this file's
// seeded copy.
constexpr const char* kMarkerBench = "marker-volume-sim";

// The corrected shape must not solve the held-out frames worse than the
// nominal one. How much better depends on the twin's drawn manufacturing
// error: at session seed 1 0.168 -> 0.102 rad, at seed 4 the nominal shape
// is already at the true shape's error (0.120 against 0.121 rad) and the
// corrected one gives 0.107. What the calibration should reach is the
// goal against the true shape below.
constexpr double kCorrectedOverNominal = 1;

// Held-out frames solved with the marker's true shape: the RMS theta error
// against the encoder (rad) over the frames with every ridge measured.
double TrueShapeThetaError(const rigs::MarkerTwin& twin, const std::vector<LocationRecording>& held_out) {
  const PoseSolver truth(twin.TrueShape());
  double sum = 0;
  int count = 0;
  for (const LocationRecording& r : held_out) {
    for (const RidgeSample& s : r.samples) {
      if (!s.l.allFinite()) continue;
      sum += std::pow(AngleDifference(truth.Solve(s.l).theta, s.theta), 2);
      ++count;
    }
  }
  return count ? std::sqrt(sum / count) : std::nan("");
}

int HeldOutFrames(const std::vector<LocationRecording>& held_out) {
  int frames = 0;
  for (const LocationRecording& r : held_out) frames += int(r.samples.size());
  return frames;
}

}  // namespace

StageResult RunMarkerStage(const Context& ctx) {
  StageResult result;
  const auto dir = ctx.out_dir / "marker-shape";
  std::filesystem::create_directories(dir);
  const std::string bench_name = std::string(kMarkerBench) + ".json";
  const auto bench =
      WriteSeededBench(ctx.fixtures_dir / "benches" / bench_name, dir / bench_name, ctx.seed, &result.seeds);
  result.files.push_back(bench);
  const auto run_dir = dir / "run";
  const auto document = dir / "marker-shape.json";
  const auto report_dir = dir / "report";
  const ToolRun run = RunTool("cal-marker",
                              {"calibrate", "--bench", bench.string(), "--run-dir", run_dir.string(), "-o",
                               document.string(), "--report", report_dir.string(), "--operator", ctx.operator_name},
                              dir / "cal-marker.log");
  result.files.push_back(run.log);
  if (run.exit_code != 0) {
    result.failures.push_back("cal-marker failed (exit " + std::to_string(run.exit_code) + "), see " +
                              run.log.string());
    return result;
  }
  result.files.push_back(document);
  result.files.push_back(report_dir / "index.html");
  const CalibrationDocument doc = ReadDocument(document);
  const ShapeCalibration calibration = ShapeCalibrationFromDocument(doc, document.string());
  const RidgeRecording recording = ReadRidgeRecording(rigs::MarkerRunRecording(run_dir));
  const rigs::MarkerRig rig = rigs::LoadMarkerRig(bench, ctx.fixtures_dir);
  const double theta_true_shape = TrueShapeThetaError(*rig.twin, recording.validation);

  const nlohmann::json& inside = doc.results.at("held_out").at("inside_span");
  const double theta_corrected = inside.at("theta_rms_corrected_rad"), t_corrected = inside.at("t_rms_corrected_mm");
  const double theta_nominal = inside.at("theta_rms_nominal_rad"), t_nominal = inside.at("t_rms_nominal_mm");
  const int frames = inside.at("frames"), all_frames = HeldOutFrames(recording.validation);
  // The floor of eqs. (20)-(21): RMS over the turn of eps delta l.
  const markerapp::NoiseFloor floor = markerapp::PredictedNoiseFloor(calibration.nominal(), recording.ridge_noise_mm);

  char line[400];
  std::snprintf(line, sizeof line,
                "%zu calibration, %d held-out locations measured in volumes: %d of %d held-out frames with every "
                "ridge; shaft offset %s",
                calibration.corrections().size(), inside.at("locations").get<int>(), frames, all_frames,
                doc.results.value("shared_shaft_offset", false) ? "shared by the locations" : "per location");
  result.lines.push_back(line);
  for (const nlohmann::json& s : doc.results.value("skipped_locations", nlohmann::json::array()))
    result.lines.push_back("calibration location left out: " + s.at("location").get<std::string>() + " " +
                           s.at("reason").get<std::string>());
  std::snprintf(line, sizeof line,
                "held-out RMS theta %.4f rad (nominal shape) -> %.4f rad (corrected, 1/%.2f); the marker's true "
                "shape on the same frames %.4f rad",
                theta_nominal, theta_corrected, theta_nominal / theta_corrected, theta_true_shape);
  result.lines.push_back(line);
  std::snprintf(line, sizeof line,
                "held-out RMS t %.4f -> %.4f mm; noise floor for the stated ridge noise %.2f mm: %.4f rad, %.4f mm",
                t_nominal, t_corrected, recording.ridge_noise_mm, floor.theta, floor.t);
  result.lines.push_back(line);
  result.numbers = {{"held_out_frames", frames},
                    {"held_out_frames_recorded", all_frames},
                    {"held_out_theta_rms_nominal_rad", theta_nominal},
                    {"held_out_theta_rms_corrected_rad", theta_corrected},
                    {"held_out_theta_rms_true_shape_rad", theta_true_shape},
                    {"held_out_t_rms_nominal_mm", t_nominal},
                    {"held_out_t_rms_corrected_mm", t_corrected},
                    {"noise_floor_theta_rad", floor.theta},
                    {"noise_floor_t_mm", floor.t}};
  result.goals.push_back({"held-out RMS theta error, corrected / nominal shape", "x", theta_corrected / theta_nominal,
                          Goal::Bound::kBelow, kCorrectedOverNominal});
  result.goals.push_back({"held-out RMS theta error, corrected / the marker's true shape (twin's truth)", "x",
                          theta_corrected / theta_true_shape, Goal::Bound::kBelow, 1.1});
  result.goals.push_back({"held-out RMS theta error / noise floor eps_theta delta l", "x", theta_corrected / floor.theta,
                          Goal::Bound::kBelow, 2});
  result.goals.push_back({"held-out RMS t error / noise floor eps_t delta l", "x", t_corrected / floor.t,
                          Goal::Bound::kBelow, 2});
  result.goals.push_back({"held-out frames with every ridge measured", "x", double(frames) / all_frames,
                          Goal::Bound::kAbove, 0.4});
  return result;
}

}  // namespace calbench::session
