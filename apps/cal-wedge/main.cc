// cal-wedge: image-to-transducer calibration of an ultrasound probe with the
// multi-wedge phantom (issue 11; Najafi et al. 2014).
//
//   cal-wedge --run DIR -o image-to-transducer.json [--phantom ID|FILE]
//             [--estimate-speed-of-sound] [--skip-bad] [--report DIR] [--force]
//   cal-wedge --bench BENCH --run-dir DIR [--resume] [--positions N] -o ... (as above)
//
// --run reads a run folder as the wedge acquisition writes it
// (rigs/protocol/wedge_protocol.h: B-mode frames and tracked poses; truth/
// is never read). --bench runs that acquisition on the bench first, into
// --run-dir (--resume continues a run that was stopped), then calibrates.
// Each frame's faces are labelled from the phantom's design placement of
// the probe and segmented; a frame where a face is missing or ambiguous is
// refused by name with the reason (--skip-bad goes on without it). Then the
// differential solve, the joint refinement (pixel spacing as the scanner
// reports it, or with the axial scale fitted: --estimate-speed-of-sound) and
// the document of kind image-to-transducer. Outputs are checked before the
// work and written atomically; an existing file is replaced only with
// --force (kept as .bak-<UTC time>).
//
// Exit status: 0 written; 1 bad input, refused data, a device failure, a
// closed stdout (nothing written); 2 usage error; 3 the document is written
// but the report folder could not be (as cal-mirror); 130 Ctrl-C (the work
// stops at the next frame, nothing written; an acquisition keeps its frames
// for --resume). apps/common/app.h: the progress and error conventions.
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>

#include "apps/cal-wedge/calibrate.h"
#include "apps/cal-wedge/report.h"
#include "apps/common/app.h"
#include "libcal/io/provenance.h"
#include "rigs/display/render_display.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/wedge_protocol.h"

namespace {

using namespace calbench;
using namespace calbench::wedge;
using app::Num;
using app::Say;
namespace fs = std::filesystem;

struct Options {
  std::string run, bench, run_dir, phantom, output, report, operator_name;
  std::vector<std::string> command_line;
  int positions = 0;
  bool resume = false, estimate_speed = false, skip_bad = false, force = false;
};

Phantom LoadPhantomArg(const std::string& arg) {
  return LoadPhantom(app::FixtureFile(arg, CALBENCH_FIXTURES_DIR, "phantoms", "phantom"));
}

// Runs the acquisition on the bench into o.run_dir; throws on a failed run.
void Acquire(const Options& o) {
  const fs::path bench_file = rigs::ResolveBenchFile(o.bench, CALBENCH_FIXTURES_DIR);
  rigs::WedgeRig rig = rigs::LoadWedgeRig(bench_file, CALBENCH_FIXTURES_DIR);
  rigs::CheckRunFolder(o.run_dir, o.resume);  // before its parameters are read from the log
  if (!o.phantom.empty()) rig.phantom = LoadPhantomArg(o.phantom);  // the phantom in the tank
  rigs::WedgeParams params = o.resume ? rigs::WedgeParamsFromRun(o.run_dir) : rig.acquisition;
  if (!o.resume && o.positions > 0) {
    // Fewer positions, still centred where the bench's default series is.
    const double centre = params.first + 0.5 * (params.positions - 1) * params.step_mm;
    params.positions = o.positions;
    params.first = centre - 0.5 * (params.positions - 1) * params.step_mm;
  }
  const rigs::RunInfo info{std::string(CALBENCH_VERSION) + "+" + CALBENCH_GIT_HASH, o.operator_name, bench_file,
                           rig.bench.sha256};
  rigs::RunControl control;
  const app::PauseRunOnInterrupt pause(control.pause_requested);
  Say("acquiring " + std::to_string(params.positions) + " frames on " + rig.bench.name + " into " + o.run_dir +
      (o.resume ? " (resumed)" : ""));
  const rigs::RunResult r = o.resume ? rigs::ResumeWedgeRun(rig, params, o.run_dir, info, control)
                                     : rigs::StartWedgeRun(rig, params, o.run_dir, info, control);
  if (r.status == rigs::RunStatus::aborted)
    app::StopIfInterrupted("during the acquisition, at step " + std::to_string(r.next_step) +
                           ": the frames acquired are kept in " + o.run_dir + " (continue with --resume); "
                           "no document written");
  if (r.status != rigs::RunStatus::completed)
    throw WedgeInputError("acquisition " + std::string(rigs::ToString(r.status)) + " at step " +
                          std::to_string(r.next_step) + ": " + r.message + "; the frames acquired are kept in " +
                          o.run_dir + " (fix the device, then continue with --resume)");
}

void PrintSegmentation(const FrameSegmentation& s) {
  std::string faces;
  int found = 0;
  for (const SegmentedFace& f : s.segmentation.faces) {
    if (!f.points.empty()) ++found;
    faces += "  " + f.name + " " + std::to_string(f.quality.inliers) + "/" + std::to_string(f.quality.expected_columns) +
             " cols " + Num(f.quality.rms_px, 2) + " px";
  }
  const size_t expected = s.expected.empty() ? 0 : s.expected.size();
  Say(s.frame + ": " + std::to_string(found) + "/" + std::to_string(expected) + " faces" +
      (s.segmentation.ok ? "" : " REFUSED: " + s.segmentation.reason) + (faces.empty() ? "" : "\n  " + faces));
}

const char* kWeakFaceAdvice =
    "  to strengthen a weak face: set the depth so that every face lies inside the image, put the focus near "
    "the faces, lower the gain if the echo saturates (raise it if the echo is faint), and move the probe over "
    "the phantom so that each face's echo crosses the image";

int RunTool(const Options& o) {
  app::CheckOutputFile("-o", o.output, o.force);
  const std::optional<rigs::RenderDisplay> display = app::PrepareReportFolder(o.report, o.force);
  if (!o.bench.empty()) Acquire(o);
  const fs::path run_dir = o.bench.empty() ? fs::path(o.run) : fs::path(o.run_dir);

  wedge::Run run = ReadRun(run_dir);
  const Phantom phantom = LoadPhantomArg(o.phantom.empty() ? run.phantom_id : o.phantom);
  Say("run " + run_dir.string() + ": " + std::to_string(run.frames.size()) + " frames, phantom " + phantom.id +
      " (" + std::to_string(phantom.faces.size()) + " faces)");
  ComputeFramePoses(phantom, run);
  const UltrasoundCalibration nominal = NominalCalibration(phantom, run);

  Say("step 1: segmenting the faces of each frame");
  std::vector<FrameSegmentation> segmentations;
  std::vector<WedgeImage> images;
  std::vector<std::string> used, refused;
  for (const wedge::Frame& f : run.frames) {
    app::StopIfInterrupted("while segmenting " + f.name + ": no document written");
    FrameSegmentation s = SegmentFrame(phantom, f, nominal);
    PrintSegmentation(s);
    if (s.segmentation.ok) {
      images.push_back(ImageOf(f, s.segmentation));
      used.push_back(f.name);
    } else {
      refused.push_back(f.name + " (" + f.image_file.string() + "): " + s.segmentation.reason);
    }
    segmentations.push_back(std::move(s));
  }
  if (!refused.empty()) {
    std::string list;
    for (const std::string& r : refused) list += "\n  " + r;
    std::fprintf(stderr, "cal-wedge: %zu of %zu frames refused:%s\n%s\n", refused.size(), run.frames.size(),
                 list.c_str(), kWeakFaceAdvice);
    if (!o.skip_bad || images.empty()) {
      std::fprintf(stderr, "nothing written%s\n", images.empty() ? " (no frame is usable)" : "; --skip-bad calibrates with the others");
      return 1;
    }
    Say("going on with the " + std::to_string(images.size()) + " frames left (--skip-bad)");
  }

  Say("step 2: differential solve, then the joint refinement over " + std::to_string(images.size()) + " frames");
  const Calibration c = Calibrate(phantom, run, images, {.estimate_speed_of_sound = o.estimate_speed});
  const WedgeRefinement& r = c.refinement;
  Say("  differential solve: RMS point-to-face " + Num(c.differential.rms_point_to_face_mm) + " mm");
  Say("  joint refinement: RMS point-to-face " + Num(r.rms_point_to_face_mm) + " mm (" +
      std::to_string(r.iterations) + " iterations" + (r.converged ? "" : ", NOT converged") + ")");
  Say("step 3: residuals per face");
  bool weak = false;
  for (const FaceResidualStats& f : r.faces) {
    const bool is_weak = f.rms_mm > 2 * r.rms_point_to_face_mm || std::abs(f.mean_mm) > 0.5 * f.rms_mm + 0.05;
    weak = weak || is_weak;
    Say("  " + f.name + ": " + std::to_string(f.count) + " points, RMS " + Num(f.rms_mm) + " mm, mean " +
        Num(f.mean_mm) + " mm" + (is_weak ? "  WEAK" : ""));
  }
  if (weak) Say(kWeakFaceAdvice);
  const SpeedOfSoundCheck& check = c.speed_check;
  if (check.disagrees && !o.estimate_speed)
    Say("warning: the residuals disagree with the scanner's speed of sound " + Num(run.assumed_speed_of_sound, 1) +
        " m/s: a fit of the axial scale gives " + Num(check.fitted_m_s, 1) + " +- " + Num(check.sigma_m_s, 1) +
        " m/s (RMS point-to-face " + Num(check.rms_fitted_mm) + " mm instead of " + Num(check.rms_nominal_mm) +
        " mm); check the medium's temperature, or rerun with --estimate-speed-of-sound");
  if (o.estimate_speed)
    Say("speed of sound estimated: " + Num(r.speed_of_sound_m_s, 1) + " +- " + Num(check.sigma_m_s, 1) +
        " m/s (scanner assumes " + Num(run.assumed_speed_of_sound, 1) + ")");
  const int width = run.frames.front().image.width, height = run.frames.front().image.height;
  Say("predicted point reconstruction error (centre and corners): " +
      Num(PredictedReconstructionRms(r, width, height)) + " mm RMS");

  ProvenanceRequest req;
  req.tool = "cal-wedge";
  req.operator_name = o.operator_name;
  req.inputs.push_back(run_dir / "manifest.json");
  for (const wedge::Frame& f : run.frames)
    for (const std::string& u : used)
      if (u == f.name) req.inputs.push_back(f.image_file), req.inputs.push_back(f.record_file);
  req.fixture_ids = {phantom.id};
  req.command_line = o.command_line;
  const CalibrationDocument doc = MakeImageToTransducerDocument(phantom, run, c, images, used, MakeProvenance(req));
  app::StopIfInterrupted("before the document was written: no document written");
  const WriteResult w = WriteDocument(o.output, doc, {.force = o.force});
  Say("image-to-transducer: " + w.path.string());
  if (w.backup) Say("(the previous document is kept as " + w.backup->string() + ")");
  if (!o.report.empty() &&
      !app::WriteReport(
          "cal-wedge", [&] { return WriteWedgeReport(o.report, phantom, run, segmentations, c, o.force); },
          "the document " + o.output + " is written"))
    return 3;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ultrasound image-to-transducer calibration with the multi-wedge phantom"};
  Options o;
  o.command_line = calbench::CommandLine(argc, argv);
  auto* run = app.add_option("--run", o.run, "a wedge run folder (frames and tracked poses) to calibrate from");
  auto* bench = app.add_option("--bench", o.bench, "run the wedge acquisition on this bench (file or id) first")
                    ->excludes(run);
  app.add_option("--run-dir", o.run_dir, "with --bench: the run folder to acquire into")->needs(bench);
  app.add_flag("--resume", o.resume, "with --bench: continue the run in --run-dir")->needs(bench);
  app.add_option("--positions", o.positions, "with --bench: stage positions (default: the bench's)")
      ->needs(bench)
      ->check(CLI::Range(1, 1000));
  app.add_option("--phantom", o.phantom, "phantom id (fixtures/phantoms) or file (default: the run's; with --bench: the phantom in the tank, default the bench's)");
  app.add_option("-o,--output", o.output, "calibration document to write (kind image-to-transducer)")->required();
  app.add_flag("--estimate-speed-of-sound", o.estimate_speed,
               "fit the axial scale (the medium's speed of sound) instead of trusting the scanner's");
  app.add_flag("--skip-bad", o.skip_bad, "calibrate without the refused frames instead of stopping");
  app.add_option("--report", o.report, "also write a report folder (absent or empty; replaced only with --force)");
  app.add_flag("--force", o.force, "replace existing outputs (the old document is kept as .bak-<UTC time>)");
  if (const char* user = std::getenv("USER")) o.operator_name = user;
  app.add_option("--operator", o.operator_name, "operator name (default $USER)");
  try {
    app.parse(argc, argv);
    if (o.run.empty() && o.bench.empty()) throw CLI::RequiredError("--run or --bench");
    if (!o.bench.empty() && o.run_dir.empty()) throw CLI::RequiredError("--run-dir");
    if (o.resume && o.positions > 0)
      throw CLI::ValidationError("--positions", "the run in --run-dir fixes the positions; drop it with --resume");
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return app::RunReportingErrors("cal-wedge", [&] { return RunTool(o); });
}
