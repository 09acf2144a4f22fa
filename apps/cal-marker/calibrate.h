// cal-marker calibrate: the marker shape calibration (Section IV-B, eq. 38)
// from a ridge recording (libcal/marker/ridge_recording.h): the fit at the
// calibration locations, the errors at the recording's held-out locations
// before and after the correction, the marker-shape calibration document
// and its report page (f* against the nominal shape as Fig. 18, the CV
// orders, the held-out errors).
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "apps/cal-marker/app_common.h"
#include "apps/cal-marker/solve.h"
#include "libcal/marker/ridge_recording.h"
#include "libcal/marker/shape_calibration.h"
#include "libcal/report/html_report.h"

namespace calbench::markerapp {

struct CalibrateArgs {
  std::string recording;        // --recording FILE
  std::string volumes;          // --volumes DIR: recorded locations (libcal/marker/volume_recording.h)
  std::string bench, run_dir;   // --bench BENCH --run-dir DIR: record first
  bool resume = false;          // --resume: continue the run in --run-dir
  bool keep_volumes = false;    // --keep-volumes: the bench keeps the volumes it images (<run>/volumes)
  // With --bench: override the bench's protocol parameters (0: the bench's).
  double turns = 0;
  int frames_per_turn = 0, validation_locations = -1;
  std::string shape;            // --shape: the nominal shape (default: the recording's)
  std::string output;           // -o: the marker-shape document
  int method = 1;               // the correction the held-out errors are given for
  ShapeCalibrationOptions fit;  // --mm-per-radian, --max-order, --shared-shaft-offset
};

// The ridge frames of a folder of recorded locations (--volumes): each
// location's volumes tracked (TurnTrack via TrackRecordedLocation), one
// progress line per location; a location that cannot be used (unreadable
// or inconsistent manifest, too few tracked frames) is named in `skipped`
// ({"location", "reason"}) and left out. Throws RidgeRecordingError naming
// the skipped locations when fewer than 4 calibration locations remain.
RidgeRecording RecordingFromVolumes(const std::filesystem::path& dir, const std::string& shape_argument,
                                    const std::filesystem::path& fixtures, int min_ridge_samples,
                                    nlohmann::json& skipped);

// The subcommand and its options (--report, --force are added by the caller).
CLI::App* AddCalibrateCommand(CLI::App& app, CalibrateArgs& args);
// Throws CLI::ParseError for a combination the options cannot express.
void CheckCalibrateArgs(const CalibrateArgs& args);
int RunCalibrate(const CalibrateArgs& args, const CommonOptions& common, const std::filesystem::path& fixtures);

// The errors of the solve at one held-out location against the encoder
// (theta) and the recorded shaft displacement (t, after removing the mean
// over the location: the location's own offset along the shaft is unknown
// to the recording, as in the calibration; with a shared shaft offset
// (ShapeCalibrationOptions::shared_shaft_offset) the t of every location
// is known relative to one place, so the one mean over all held-out frames
// is removed instead, and a shift along the shaft that changes from
// location to location counts as error).
struct HeldOutLocation {
  MarkerLocation where;
  bool inside = true;   // inside the box the calibration locations span in (x, z, phi)
  double distance = 0;  // d_m of eq. (38) to the nearest calibration location, mm
  int frames = 0;       // frames with every ridge detected (the others are skipped)
  double theta_rms_nominal = 0, theta_rms_corrected = 0;  // rad
  double t_rms_nominal = 0, t_rms_corrected = 0;          // mm
};

struct HeldOutSummary {
  int locations = 0, frames = 0;
  double theta_rms_nominal = 0, theta_rms_corrected = 0;  // RMS over all frames
  double t_rms_nominal = 0, t_rms_corrected = 0;
};

std::vector<HeldOutLocation> EvaluateHeldOut(const ShapeCalibration& calibration,
                                             const std::vector<LocationRecording>& validation, CorrectionMethod method,
                                             bool shared_shaft_offset = false);
HeldOutSummary Summarise(const std::vector<HeldOutLocation>& held_out, bool inside);

// The noise floor of eqs. (20)-(21) for ridge noise delta_l: RMS over the
// turn of eps_theta delta_l (rad) and eps_t delta_l (mm) of the shape.
struct NoiseFloor {
  double theta = 0, t = 0;
};
NoiseFloor PredictedNoiseFloor(const MarkerShape& shape, double delta_l);

// The report page of a calibration (with the held-out errors when there are any).
// shared_shaft_offset: the fit's (ShapeCalibrationOptions), stated on the page.
report::HtmlReport CalibrationReport(const ShapeCalibration& calibration, const RidgeRecording& recording,
                                     const std::vector<HeldOutLocation>& held_out, CorrectionMethod method,
                                     bool shared_shaft_offset = false);

}  // namespace calbench::markerapp
