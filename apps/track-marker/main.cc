// track-marker: the marker tracker (Stoll, Ren, Dupont 2012, Section IV-A)
// over a sequence of 3-D ultrasound volumes (issue 13).
//
//   track-marker --volumes PATH... -o poses.jsonl|poses.csv
//                [--shape ID|FILE | --calibration marker-shape.json]
//                [--probe ID|FILE] [--rate HZ] [--report DIR] [--force]
//   track-marker --twin [--twin-volumes N] [--twin-speed MM_S] [--twin-jump-at K]
//                [--twin-jump-mm MM] [--twin-exit-at K] [--twin-save DIR] -o ... (as above)
//
// --volumes: files, folders (their .mha/.mhd files in name order) or glob
// patterns. --twin renders a simulated sequence with the volume twin
// (rigs/ultrasound/volume_twin.h) along a straight trajectory with a
// constant roll rate, optionally with a jump or the marker leaving the
// volume, and writes the truth beside each pose. The marker shape is a
// fixture (--shape, default the paper's tracking marker stoll2012-example2)
// or the nominal shape of a marker-shape calibration document
// (--calibration), whose corrected shape is then used at each location.
// The probe fixture (--probe, default x4-volume) gives the apex of the
// volumes (frame A), the volume rate and, when --probe is given, the grid
// every volume must have; otherwise the first volume's grid.
//
// Output: one row per volume (apps/track-marker/output.h) with T_im_M and
// its flags, written atomically at the end; an existing file is replaced
// only with --force (kept as .bak-<UTC time>). Progress: one line per volume,
// flushed.
//
// Exit status: 0 the run is written (volumes that could not be measured are
// named in it); 1 the run failed (no input, unreadable shape or
// calibration, not a single pose, the output not written); 2 usage error;
// 3 the poses are written but the report folder could not be; 130 Ctrl-C
// (stops before the next volume, nothing written). A closed stdout stops the
// run with exit 1 (apps/common/app.h).
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "apps/common/app.h"
#include "apps/track-marker/output.h"
#include "apps/track-marker/report.h"
#include "apps/track-marker/sequence.h"
#include "libcal/io/atomic_file.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"
#include "libcal/marker/marker_tracker.h"
#include "libcal/marker/shape_calibration_document.h"
#include "rigs/display/render_display.h"
#include "rigs/ultrasound/volume_twin.h"

namespace {

using namespace calbench;
using namespace calbench::trackmarker;
using app::Num;
using app::Say;
using app::UsageError;
namespace fs = std::filesystem;

struct Options {
  std::vector<std::string> volumes;
  bool twin = false;
  Trajectory trajectory;
  int jump_at = -1, exit_at = -1;
  double jump_mm = 5;
  std::string twin_save;
  std::string shape = "stoll2012-example2", calibration, probe, output, report;
  bool probe_given = false;
  double rate_hz = 0;
  double surface_radius_mm = 1.5;
  double min_ridge_height_mm = 0.15;
  bool force = false;
  std::uint64_t seed = 1;
};

// A fixture id (under fixtures/<folder>) or a file.
fs::path FixtureFile(const std::string& arg, const std::string& folder, const std::string& what) {
  return app::FixtureFile(arg, CALBENCH_FIXTURES_DIR, folder, what);
}

std::string Describe(const TrackedVolume& r) {
  std::string s = "volume " + std::to_string(r.index) + " " + r.source + ": " + ToString(r.status) + " (filter " +
                  ToString(r.filter) + ")";
  if (r.T_im_M) {
    const Eigen::Vector3d p = r.T_im_M->translation();
    s += " marker at (" + Num(p.x(), 2) + ", " + Num(p.y(), 2) + ", " + Num(p.z(), 2) + ") mm, theta " +
         Num(r.theta, 3) + " rad, t " + Num(r.t, 2) + " mm";
  }
  if (!r.detail.empty() && r.status != TrackStatus::kOk) s += "\n  " + r.detail;
  return s;
}

int RunTool(const Options& o) {
  app::CheckOutputFile("-o", o.output, o.force);
  const std::optional<rigs::RenderDisplay> display = app::PrepareReportFolder(o.report, o.force);
  if (!o.twin_save.empty() && !fs::is_directory(o.twin_save))
    throw UsageError("--twin-save " + o.twin_save + ": not a folder");

  const rigs::VolumeProbe probe =
      rigs::ReadVolumeProbeFile(FixtureFile(o.probe.empty() ? "x4-volume" : o.probe, "transducers", "--probe").string());
  VolumeGeometry geometry;
  geometry.apex = probe.apex_im;
  if (o.probe_given || o.twin) {
    geometry.size = probe.size;
    geometry.spacing = probe.spacing;
  }
  const double rate = o.rate_hz > 0 ? o.rate_hz : probe.volume_rate_hz;

  MarkerTrackerOptions options;
  options.detection.surface_radius_mm = o.surface_radius_mm;
  options.detection.min_height_mm = o.min_ridge_height_mm;
  std::optional<MarkerTracker> tracker;
  if (!o.calibration.empty()) {
    const CalibrationDocument doc = ReadDocument(o.calibration);
    tracker.emplace(ShapeCalibrationFromDocument(doc, o.calibration), geometry, options);
    Say("marker-shape calibration " + o.calibration + ": shape " + tracker->shape().name() + " corrected at " +
        std::to_string(tracker->calibration()->corrections().size()) + " locations");
  } else {
    const fs::path file = FixtureFile(o.shape, "markers", "--shape");
    tracker.emplace(ReadMarkerShapeFile(file.string()), geometry, options);
    Say("marker shape " + tracker->shape().name() + " (" + file.string() + "), nominal (no calibration)");
  }

  std::vector<fs::path> files;
  std::optional<rigs::VolumeTwin> twin;
  Trajectory trajectory = o.trajectory;
  trajectory.rate_hz = rate;
  if (o.jump_at >= 0) trajectory.jump_at = o.jump_at, trajectory.jump_mm = {o.jump_mm, 0, 0};
  if (o.exit_at >= 0) trajectory.exit_at = o.exit_at;
  if (o.twin) {
    rigs::MarkedInstrument instrument{tracker->shape()};
    rigs::VolumeScanSettings settings;
    settings.seed = o.seed;
    twin.emplace(probe, instrument, settings);
    Say("simulated sequence: " + std::to_string(trajectory.volumes) + " volumes of " + probe.id + " at " + Num(rate, 1) +
        " volumes/s" + (trajectory.jump_at ? ", a jump of " + Num(o.jump_mm, 1) + " mm at volume " + std::to_string(*trajectory.jump_at) : "") +
        (trajectory.exit_at ? ", the marker out of the volume from volume " + std::to_string(*trajectory.exit_at) : ""));
  } else {
    files = ListVolumeFiles(o.volumes);
    Say(std::to_string(files.size()) + " volume files, " + Num(rate, 1) + " volumes/s");
  }

  const int count = o.twin ? trajectory.volumes : int(files.size());
  std::vector<TrackedVolume> results;
  std::vector<std::optional<VolumeTruthRow>> truth;
  std::optional<TrackedVolume> shown;
  for (int k = 0; k < count; ++k) {
    app::StopIfInterrupted("at volume " + std::to_string(k) + " of " + std::to_string(count) + ": " + o.output +
                           " not written (the poses are written at the end)");
    const double time = k / rate;
    const bool keep = !shown;  // the first measured volume's slice goes into the report
    TrackedVolume r;
    if (o.twin) {
      const rigs::SimulatedVolume sv = twin->Render(TrajectoryPose(trajectory, k), std::uint64_t(k));
      const std::string name = "twin-" + std::to_string(k);
      if (!o.twin_save.empty()) {
        char file[64];
        std::snprintf(file, sizeof file, "volume-%04d.mha", k);
        WriteVolumeFile(sv.volume, (fs::path(o.twin_save) / file).string(), VolumeFileType::kUchar, {.force = o.force});
      }
      r = tracker->Track(sv.volume, time, name, keep && !o.report.empty());
      truth.push_back(VolumeTruthRow{sv.truth.T_im_M, sv.truth.theta, sv.truth.t, sv.truth.marker_in_view});
    } else {
      const std::string name = files[std::size_t(k)].string();
      try {
        const Volume v = ReadVolumeFile(name);
        r = tracker->Track(v, time, name, keep && !o.report.empty());
      } catch (const VolumeError& e) {
        r = tracker->Skip(time, name, TrackStatus::kUnreadable, e.detail());
      }
    }
    Say(Describe(r));
    if (keep && r.measured && r.detection) shown = r;
    r.segmentation.reset();  // the copy in shown keeps them; a long run must not
    r.detection.reset();
    results.push_back(std::move(r));
  }

  int posed = 0, jumps = 0;
  for (const TrackedVolume& r : results) posed += r.T_im_M ? 1 : 0, jumps += r.status == TrackStatus::kJump ? 1 : 0;
  app::StopIfInterrupted("before the poses were written: " + o.output + " not written");
  const WriteResult w = WriteFileAtomically(o.output, FormatTrack(results, truth, FormatOf(o.output)), {.force = o.force});
  Say("poses: " + w.path.string() + " (" + std::to_string(posed) + " of " + std::to_string(count) +
      " volumes with a pose, " + std::to_string(jumps) + " jumps)");
  if (w.backup) Say("(the previous file is kept as " + w.backup->string() + ")");
  const TruthErrors e = CompareWithTruth(results, truth);
  if (e.count > 0)
    Say("against the truth: position RMS " + Num(e.position_rms_mm) + " mm (max " + Num(e.position_max_mm) +
        " mm), theta RMS " + Num(e.theta_rms_rad, 4) + " rad, axis RMS " + Num(e.axis_rms_rad, 4) + " rad over " +
        std::to_string(e.count) + " volumes");
  const auto write_report = [&] {
    return TrackReport("track-marker: " + tracker->shape().name() + " over " + std::to_string(count) + " volumes",
                       results, truth, shown ? &*shown : nullptr)
        .Write(o.report, {.force = o.force});
  };
  if (!o.report.empty() && !app::WriteReport("track-marker", write_report, "the poses " + o.output + " are written"))
    return 3;
  if (posed == 0) {
    std::fprintf(stderr, "track-marker: no volume gave a marker pose (the reasons per volume are in %s)\n",
                 o.output.c_str());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"track a passive echogenic marker through a sequence of 3-D ultrasound volumes"};
  Options o;
  auto* volumes = app.add_option("--volumes", o.volumes, "volume files (.mha/.mhd), folders or glob patterns");
  auto* twin = app.add_flag("--twin", o.twin, "render a simulated sequence with the volume twin instead")->excludes(volumes);
  app.add_option("--twin-volumes", o.trajectory.volumes, "with --twin: volumes in the sequence")
      ->needs(twin)
      ->check(CLI::Range(1, 100000));
  app.add_option("--twin-speed", o.trajectory.velocity_mm_s.x(), "with --twin: the marker's lateral speed (mm/s)")
      ->needs(twin);
  app.add_option("--twin-roll-rate", o.trajectory.roll_rate_rad_s, "with --twin: the marker's roll rate (rad/s)")
      ->needs(twin);
  app.add_option("--twin-jump-at", o.jump_at, "with --twin: from this volume on, the marker is displaced (a jump)")
      ->needs(twin)
      ->check(CLI::NonNegativeNumber);
  app.add_option("--twin-jump-mm", o.jump_mm, "with --twin-jump-at: the lateral displacement (mm)")->needs(twin);
  app.add_option("--twin-exit-at", o.exit_at, "with --twin: from this volume on, the marker is out of the volume")
      ->needs(twin)
      ->check(CLI::NonNegativeNumber);
  app.add_option("--twin-save", o.twin_save, "with --twin: also write each volume as DIR/volume-NNNN.mha")->needs(twin);
  app.add_option("--seed", o.seed, "with --twin: the noise seed")->needs(twin);
  auto* shape = app.add_option("--shape", o.shape, "marker shape: fixtures/markers id or file (default stoll2012-example2)");
  app.add_option("--calibration", o.calibration, "marker-shape calibration document (its corrected shape is used)")
      ->excludes(shape);
  auto* probe = app.add_option("--probe", o.probe,
                               "probe fixture id (fixtures/transducers) or file: the apex, the rate and the grid every "
                               "volume must have (default x4-volume for the apex and rate; the grid of the first volume)");
  app.add_option("--surface-radius", o.surface_radius_mm,
                 "radius of the surface whose echo refines the axis (mm): the axis is moved to lie this far "
                 "below the echo's peak line (default 1.5: the paper's 3 mm steel tube, whose echo through the thin "
                 "sleeve is the strongest: on the volume twin 0.5 through the sleeve against the sleeve's own 0.2)")
      ->check(CLI::PositiveNumber);
  app.add_option("--min-ridge-height", o.min_ridge_height_mm,
                 "a ridge candidate must rise this far above the sleeve's surface contour (mm; default 0.15: the "
                 "paper's 0.5 mm tubes protrude ~0.4 mm, which the point-spread function blurs to 0.2-0.4 mm; "
                 "speckle on a bare shaft rises 0.1-0.17 mm)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--rate", o.rate_hz, "volumes per second (default: the probe's)")->check(CLI::PositiveNumber);
  app.add_option("-o,--output", o.output, "poses to write: .jsonl (JSON lines) or .csv")->required();
  app.add_option("--report", o.report, "also write a report folder (absent or empty; replaced only with --force)");
  app.add_flag("--force", o.force, "replace existing outputs (the old file is kept as .bak-<UTC time>)");
  try {
    app.parse(argc, argv);
    if (o.volumes.empty() && !o.twin) throw CLI::RequiredError("--volumes or --twin");
    o.probe_given = probe->count() > 0;
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return app::RunReportingErrors("track-marker", [&] { return RunTool(o); });
}
