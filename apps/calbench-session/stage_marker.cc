// Stage: marker shape calibration (issue 12; Stoll, Ren, Dupont 2012,
// Section IV-B): cal-marker records the paper's 15 calibration locations
// and the bench's held-out locations on a seeded copy of the marker bench
// (robot + roll axis + marker twin) and fits the marker-shape document.
// Measured against the acceptance at the held-out locations:
// - systematic: the twin's noiseless ridges (its true shape and acoustic
//   shift) solved with the nominal shape and with the document's corrected
//   shape; the corrected RMS theta error must be <= 1/5 of the nominal one;
// - with noise: cal-marker's held-out RMS theta and t errors (against the
//   encoder) within 2x the noise floor eps delta l of eqs. (20)-(21).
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

constexpr int kTurnSamples = 360;  // rolls per held-out location of the systematic check

struct Systematic {
  double nominal = 0, corrected = 0;  // RMS theta error (rad)
};

// The noiseless solve at the held-out locations, nominal and corrected.
Systematic SystematicThetaError(const rigs::MarkerTwin& twin, const ShapeCalibration& calibration,
                                const std::vector<LocationRecording>& held_out) {
  const PoseSolver nominal(calibration.nominal());
  double sum_nominal = 0, sum_corrected = 0;
  int count = 0;
  for (const LocationRecording& r : held_out) {
    const PoseSolver corrected(calibration.CorrectedShape(r.where));
    for (int k = 0; k < kTurnSamples; ++k) {
      const double theta = 2 * std::numbers::pi * (k + 0.5) / kTurnSamples;
      const Eigen::VectorXd l = twin.TrueRidges(r.where, theta, 0);
      sum_nominal += std::pow(AngleDifference(nominal.Solve(l).theta, theta), 2);
      sum_corrected += std::pow(AngleDifference(corrected.Solve(l).theta, theta), 2);
      ++count;
    }
  }
  return {std::sqrt(sum_nominal / count), std::sqrt(sum_corrected / count)};
}

}  // namespace

StageResult RunMarkerStage(const Context& ctx) {
  StageResult result;
  const auto dir = ctx.out_dir / "marker-shape";
  std::filesystem::create_directories(dir);
  const auto bench = WriteSeededBench(ctx.fixtures_dir / "benches" / "marker-sim.json", dir / "marker-sim.json",
                                      ctx.seed, &result.seeds);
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
  const Systematic systematic = SystematicThetaError(*rig.twin, calibration, recording.validation);

  const nlohmann::json& inside = doc.results.at("held_out").at("inside_span");
  const double theta_noisy = inside.at("theta_rms_corrected_rad"), t_noisy = inside.at("t_rms_corrected_mm");
  const double theta_nominal = inside.at("theta_rms_nominal_rad");
  // The floor of eqs. (20)-(21): RMS over the turn of eps delta l.
  const markerapp::NoiseFloor floor = markerapp::PredictedNoiseFloor(calibration.nominal(), recording.ridge_noise_mm);
  const double floor_theta = floor.theta, floor_t = floor.t;

  char line[320];
  std::snprintf(line, sizeof line,
                "%zu calibration, %d held-out locations: systematic RMS theta error %.4f rad (nominal shape) -> "
                "%.4f rad (corrected, 1/%.1f)",
                calibration.corrections().size(), inside.at("locations").get<int>(), systematic.nominal,
                systematic.corrected, systematic.nominal / systematic.corrected);
  result.lines.push_back(line);
  std::snprintf(line, sizeof line,
                "with ridge noise %.2f mm: RMS theta %.4f -> %.4f rad, RMS t %.4f mm (noise floor %.4f rad, %.4f mm)",
                recording.ridge_noise_mm, theta_nominal, theta_noisy, t_noisy, floor_theta, floor_t);
  result.lines.push_back(line);
  result.numbers = {{"systematic_theta_rms_nominal_rad", systematic.nominal},
                    {"systematic_theta_rms_corrected_rad", systematic.corrected},
                    {"held_out_theta_rms_nominal_rad", theta_nominal},
                    {"held_out_theta_rms_corrected_rad", theta_noisy},
                    {"held_out_t_rms_corrected_mm", t_noisy},
                    {"noise_floor_theta_rad", floor_theta},
                    {"noise_floor_t_mm", floor_t}};
  result.goals.push_back({"systematic theta error, corrected / nominal shape (held-out)", "x",
                          systematic.corrected / systematic.nominal, Goal::Bound::kBelow, 0.2});
  result.goals.push_back({"held-out RMS theta error / noise floor eps_theta delta l", "x", theta_noisy / floor_theta,
                          Goal::Bound::kBelow, 2});
  result.goals.push_back({"held-out RMS t error / noise floor eps_t delta l", "x", t_noisy / floor_t,
                          Goal::Bound::kBelow, 2});
  return result;
}

}  // namespace calbench::session
