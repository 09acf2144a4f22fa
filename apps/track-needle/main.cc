// track-needle: the needle paper's tracker (Najafi et al. 2015). Per frame:
// marking edge points (extracted from the image, or read from --points),
// the closed-form pose, the needle line in camera, transducer and
// ultrasound-image coordinates and where it meets the image plane; printed,
// logged (CSV or JSON lines) and, with --report, drawn. --sensitivity runs
// the paper's Monte-Carlo sensitivity study instead (Fig. 12).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <optional>

#include "rigs/tracking/needle_calibration.h"
#include "apps/track-needle/frames.h"
#include "apps/track-needle/report.h"
#include "rigs/tracking/needle_tracking.h"
#include "libcal/io/atomic_file.h"
#include "rigs/display/render_display.h"

namespace {

using namespace calbench;
using namespace calbench::track_needle;

struct Options {
  CalibrationPaths calibration;
  std::vector<std::string> images;
  std::string points, device, backend = "v4l2", log, report;
  int frames = 1, simulate = 0;
  unsigned seed = 1;
  double spacing = 10, tip_to_first = 0, edge_sigma = 2.5, needle_diameter = 1.3;
  std::vector<double> spacings;
  std::vector<double> tip_towards;
  bool refine = false, force = false;
  bool sensitivity = false;
  int trials = 500;
  std::string out, sweep;
};

// The study's tables (README "Sensitivity"), one CSV block per --sweep:
// study (every curve with its geometry and every error measure), readings
// (the tilt curve under the other readings of the set-up), placements
// (every fixed camera placement that sees the tilt curve), calibration
// (Fig. 12e's 1 deg errors at 60 mm, both pivots, the least over placements).
void PrintRows(const std::string& label, const std::vector<SensitivityRow>& rows) {
  for (const SensitivityRow& r : rows) {
    std::cout << label << "," << r.scenario << "," << r.value << "," << r.target_depth_mm << ","
              << r.camera_to_edges_mm << "," << r.edges_to_target_mm << "," << r.edges_outside_imager << ","
              << r.rms_direction_deg << "," << r.rms_error_mm << "," << r.rms_line_distance_mm << ","
              << r.rms_tip_error_mm << "," << r.failures << "\n";
  }
  const auto least = std::min_element(rows.begin(), rows.end(), [](const SensitivityRow& a, const SensitivityRow& b) {
    return a.rms_error_mm < b.rms_error_mm;
  });
  if (least != rows.end() && rows.front().scenario == "tilt" && rows.back().scenario == "tilt") {
    std::cout << "# " << label << ": least intersection error at " << least->value << " deg\n";
  }
}

void PrintCounts(const std::string& name, const std::vector<int>& counts) {
  std::cout << name;
  for (int c : counts) std::cout << "," << c;
  std::cout << "\n";
}

void RunSweep(const std::string& sweep, const LensModel& camera, const SensitivityOptions& so) {
  std::cout << std::setprecision(4);
  const RigidTransform fixed = SensitivityCameraPose(so.geometry, *so.camera);
  if (sweep == "study" || sweep == "readings") {
    std::cout << "reading,scenario,value,target_depth_mm,camera_to_edges_mm,edges_to_target_mm,"
                 "edges_outside_imager,direction_deg,intersection_mm,line_distance_mm,tip_mm,failures\n";
  }
  if (sweep == "study") PrintRows("fixed-fitted", RunSensitivityStudy(camera, so));
  if (sweep == "readings") {
    PrintRows("fixed-fitted", TiltCurve(camera, so, [&](const NeedleConfiguration&) { return fixed; }));
    const RigidTransform near =
        SensitivityCameraPose(so.geometry, CameraViewingMiddleEdge(so.geometry, so.base, so.base, 40));
    PrintRows("fixed-40mm", TiltCurve(camera, so, [&](const NeedleConfiguration&) { return near; }));
    const double distance = EvaluateConfiguration(camera, so.geometry, fixed, so.base, so.base, 0, {}, 1, 0)
                                .camera_to_edges_mm;
    PrintRows("following", TiltCurve(camera, so, [&](const NeedleConfiguration& c) {
                    return SensitivityCameraPose(so.geometry,
                                                 CameraViewingMiddleEdge(so.geometry, so.base, c, distance));
                  }));
    SensitivityOptions markings = so;
    markings.geometry.pivot = NeedlePivot::kMarkings;
    markings.camera.reset();
    const RigidTransform refit = SensitivityCameraPose(markings.geometry, StudyCameraPlacement(camera, markings));
    PrintRows("markings-pivot", TiltCurve(camera, markings, [&](const NeedleConfiguration&) { return refit; }));
  }
  if (sweep == "placements") {
    for (double max_distance : {130.0, 170.0, 250.0}) {
      const PlacementSurvey s = SurveyCameraPlacements(camera, so, max_distance, 4);
      std::cout << "# " << s.placements << " fixed placements (4 mm grid) see the tilt curve, farthest edge <= "
                << max_distance << " mm; least err(65)/least err(others) " << s.least_ratio_last_to_others
                << "; where 65 deg is the least, its error is >= " << s.last_error_where_least_mm << " mm\n"
                << "least_at_tilt_deg";
      for (double t : s.tilts_deg) std::cout << "," << t;
      std::cout << "\n";
      PrintCounts("intersection", s.least_intersection);
      PrintCounts("line_distance", s.least_line_distance);
      PrintCounts("tip", s.least_tip);
    }
  }
  if (sweep == "calibration") {
    std::cout << "axis,depth_mm,image_origin_mm,camera_centre_mm,least_camera_centre_mm,at_height_mm,at_elevation_mm\n";
    const char* names[] = {"alpha", "beta", "gamma"};
    NeedleConfiguration deep = so.base;
    deep.depth_mm = 60;
    for (int axis = 0; axis < 3; ++axis) {
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(so.calibration_error_deg * M_PI / 180, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
      auto at = [&](CalibrationErrorPivot pivot) {
        return EvaluateConfiguration(camera, so.geometry, fixed, so.base, deep, 0, {R, pivot}, 1, 0).rms_error_mm;
      };
      const PlacementError least =
          CalibrationErrorOverPlacements(camera, so, axis, 60, CalibrationErrorPivot::kCameraCentre);
      std::cout << names[axis] << ",60," << at(CalibrationErrorPivot::kImageOrigin) << ","
                << at(CalibrationErrorPivot::kCameraCentre) << "," << least.error_mm << ","
                << least.placement.height_mm << "," << least.placement.elevation_mm << "\n";
    }
  }
}

int RunSensitivity(const Options& o) {
  SensitivityOptions so;
  so.trials = o.trials;
  so.seed = o.seed;
  so.edge_sigma_px = o.edge_sigma;
  std::optional<LensModel> lens;
  if (!o.calibration.camera.empty()) lens = LoadCameraIntrinsics(o.calibration.camera).first;
  const LensModel camera = lens ? *lens : SensitivityPinholeCamera();
  so.camera = StudyCameraPlacement(camera, so);
  std::cout << "sensitivity: " << so.trials << " trials per value, sigma " << so.edge_sigma_px << " px, camera "
            << camera.name() << " " << so.camera->height_mm << " mm above the skin, " << so.camera->elevation_mm
            << " mm out of the image plane (the closest that sees the tilt curve)\n"
            << std::flush;
  if (!o.sweep.empty()) {
    RunSweep(o.sweep, camera, so);
    return 0;
  }
  const std::vector<SensitivityRow> rows = RunSensitivityStudy(camera, so);
  const std::string csv = SensitivityCsv(rows);
  std::cout << csv << std::flush;
  if (o.out.empty()) return 0;
  std::filesystem::create_directories(o.out);
  WriteFileAtomically(std::filesystem::path(o.out) / "sensitivity.csv", csv, {.force = o.force});
  report::CheckReportFolder(std::filesystem::path(o.out) / "report", o.force);
  rigs::RenderDisplay display;
  SensitivityReport(rows, so).Write(std::filesystem::path(o.out) / "report", {.force = o.force});
  std::cout << "wrote " << o.out << "/sensitivity.csv and " << o.out << "/report/index.html\n";
  return 0;
}

std::unique_ptr<FrameSource> OpenFrames(const Options& o, const TrackerCalibration& cal) {
  if (!o.device.empty()) return OpenDevice(o.backend, o.device, o.frames);
  if (o.simulate > 0) return OpenSimulated(cal.lens, o.simulate, o.seed);
  return OpenImageFiles(o.images);
}

int RunTracker(const Options& o) {
  const TrackerCalibration cal = LoadTrackerCalibration(o.calibration);
  std::cout << "calibration: " << o.calibration.camera << " (" << cal.camera_source << "), "
            << o.calibration.camera_to_transducer
            << (o.calibration.image_to_transducer.empty() ? "" : ", " + o.calibration.image_to_transducer)
            << "; read through " << CalibrationLibrary() << "\n"
            << std::flush;
  TrackOptions to;
  to.spacing_mm = o.spacing;
  to.markings.spacings_mm = o.spacings;
  to.markings.tip_to_first_edge_mm = o.tip_to_first;
  to.refine = o.refine;
  to.refinement.edge_sigma_px = o.edge_sigma;
  to.needle_radius_mm = o.needle_diameter / 2;

  std::optional<LogFormat> format;
  std::ofstream log;
  if (!o.log.empty()) {
    format = LogFormatFor(o.log);
    if (std::filesystem::exists(o.log) && !o.force) {
      throw std::runtime_error(o.log + ": exists; give another --log or --force to replace it");
    }
    log.open(o.log);
    if (!log) throw std::runtime_error(o.log + ": cannot be written");
    WriteLogHeader(log, *format);
  }
  std::vector<ReportFrame> kept;
  int with_needle = 0, total = 0;
  auto record = [&](ReportFrame f) {
    ++total;
    with_needle += f.result.found ? 1 : 0;
    std::cout << Summary(f.result) << "\n" << std::flush;
    if (format) WriteLogLine(log, *format, f.result);
    if (!o.report.empty()) kept.push_back(std::move(f));
  };

  if (!o.points.empty()) {
    for (const auto& [name, points] : ReadPointsCsv(o.points)) record({TrackPoints(name, points, cal, to), {}});
  } else {
    const std::unique_ptr<FrameSource> source = OpenFrames(o, cal);
    std::optional<ImageLine2> previous;
    NeedleExtractionOptions extraction;
    if (o.tip_towards.size() == 2) extraction.tip_towards = Eigen::Vector2d(o.tip_towards[0], o.tip_towards[1]);
    NamedImage frame;
    while (source->Next(&frame)) {
      CheckImageSize(cal, frame.image.width, frame.image.height, frame.name);
      const NeedleExtraction e = ExtractNeedleFeatures(frame.image, extraction, previous);
      previous = e.found ? std::optional<ImageLine2>(e.centreline) : std::nullopt;
      record({TrackExtraction(frame.name, e, cal, to), frame.image});
    }
  }
  if (total == 0) throw std::runtime_error("no frames");
  if (!o.report.empty()) {
    rigs::RenderDisplay display;
    const auto written = TrackingReport(kept, cal).Write(o.report, {.force = o.force});
    std::cout << "report: " << (written.dir / "index.html").string() << "\n";
  }
  std::cout << with_needle << " of " << total << " frame(s) with a needle\n";
  return with_needle > 0 ? 0 : 3;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"track-needle: the needle's pose from its markings seen by a transducer-mounted camera"};
  Options o;
  app.add_option("images", o.images, "image files or glob patterns (quote the glob)");
  app.add_option("--camera", o.calibration.camera, "camera intrinsics (calbench document, mrcal, OpenCV or ROS file)");
  app.add_option("--camera-to-transducer", o.calibration.camera_to_transducer,
                 "camera-to-transducer calibration document (cal-mirror)");
  app.add_option("--image-to-transducer", o.calibration.image_to_transducer,
                 "image-to-transducer calibration document (cal-wedge): gives the ultrasound-image line");
  app.add_option("--points", o.points, "edge points CSV (frame,u,v; ordered from the tip) instead of images");
  app.add_option("--device", o.device, "camera device (/dev/videoN, or a printf pattern with --backend image_sequence)");
  app.add_option("--backend", o.backend, "capture backend: v4l2 or image_sequence")->check(CLI::IsMember({"v4l2", "image_sequence"}));
  app.add_option("--frames", o.frames, "frames to grab from --device")->check(CLI::PositiveNumber);
  app.add_option("--simulate", o.simulate, "track N frames of the simulated camera")->check(CLI::NonNegativeNumber);
  app.add_option("--seed", o.seed, "seed of the simulated frames and of --sensitivity");
  app.add_option("--spacing", o.spacing, "distance between consecutive marking edges (mm)")->check(CLI::PositiveNumber);
  app.add_option("--spacings", o.spacings, "unequal edge spacings from the tip (mm), overriding --spacing");
  app.add_option("--tip-to-first-edge", o.tip_to_first, "distance from the tip to the first visible edge (mm)");
  app.add_option("--tip-towards", o.tip_towards,
                 "image direction DX DY towards the needle's tip (default: the previous frame's, else perspective)")
      ->expected(2);
  app.add_option("--needle-diameter", o.needle_diameter,
                 "outer diameter of the needle at its markings (mm, default 1.3): the edges are seen on its surface, "
                 "the axis is half of it behind them")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--refine", o.refine, "refine the closed form by reprojection (Ceres) with covariance");
  app.add_option("--edge-sigma", o.edge_sigma, "edge-point noise (px) for the covariance and --sensitivity")
      ->check(CLI::PositiveNumber);
  app.add_option("--log", o.log, "log file: .csv or .jsonl");
  app.add_option("--report", o.report, "write a report folder");
  app.add_flag("--force", o.force, "replace an existing log or report (the old report is kept as a backup)");
  CLI::Option* sensitivity =
      app.add_flag("--sensitivity", o.sensitivity, "run the Monte-Carlo sensitivity study (Fig. 12)");
  app.add_option("--trials", o.trials, "--sensitivity: trials per value")->check(CLI::PositiveNumber);
  app.add_option("--out", o.out, "--sensitivity: folder for sensitivity.csv and report/");
  app.add_option("--sweep", o.sweep,
                 "--sensitivity: print one of the README's tables instead: study, readings, placements, calibration")
      ->check(CLI::IsMember({"study", "readings", "placements", "calibration"}))
      ->needs(sensitivity);
  CLI11_PARSE(app, argc, argv);

  const int sources = (!o.images.empty()) + (!o.points.empty()) + (!o.device.empty()) + (o.simulate > 0);
  if (!o.sensitivity && sources != 1) {
    std::cerr << "track-needle: give exactly one of: image files, --points FILE, --device DEV, --simulate N\n";
    return 2;
  }
  try {
    return o.sensitivity ? RunSensitivity(o) : RunTracker(o);
  } catch (const CalibrationRefused& e) {
    std::cerr << "track-needle: calibration refused: " << e.what() << "\n";
  } catch (const std::exception& e) {
    std::cerr << "track-needle: " << e.what() << "\n";
  }
  return 1;
}
