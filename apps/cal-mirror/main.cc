// cal-mirror: camera-to-transducer calibration with a mirror (issue 5; the
// needle paper's re-mount procedure). Images of a mirror carrying its own
// chessboard, each showing the transducer board reflected; from an image
// folder/glob or a simulated bench. Writes a camera-to-transducer document.
//
// Exit codes: 0 written; 1 input refused (bad image, too few images,
// unresolvable labelling, existing output): nothing written; 2 usage or
// fixture errors.
#include <CLI/CLI.hpp>
#include <fnmatch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "apps/cal-mirror/inputs.h"
#include "apps/cal-mirror/render.h"
#include "apps/cal-mirror/report.h"
#include "libcal/camera/opencv_api.h"
#include "libcal/io/atomic_file.h"
#include "libcal/io/provenance.h"
#include "libcal/mirror/detection.h"
#include "libcal/mirror/guidance.h"
#include "libcal/mirror/refinement.h"
#include "libcal/mirror/simulation.h"

namespace fs = std::filesystem;
using namespace calbench;

namespace {

struct Options {
  std::string images, mirror, mirror_board, transducer, transducer_board, camera, bench;
  std::string output, save_images, slab = "refraction", operator_name;
  int min_images = 3;
  bool force = false, skip_bad = false, thorough = false;
  std::string fixtures_root = CALBENCH_FIXTURES_DIR;
};

double Deg(double rad) { return rad * 180.0 / std::numbers::pi; }

// A source of images: names and a loader (files or the simulated bench).
struct ImageSource {
  std::vector<std::string> names;
  std::vector<fs::path> files;  // empty for the bench
  std::function<ImageU8(std::size_t)> load;
};

// Everything but the images.
struct Inputs {
  std::optional<MirrorSetup> setup;
  TransducerFixture transducer;
  std::vector<std::string> fixture_ids;
  std::vector<fs::path> input_files;
  std::optional<RigidTransform> truth;
};

SlabModel ParseSlab(const std::string& s) {
  if (s == "refraction") return SlabModel::kRefraction;
  if (s == "glass-thickness") return SlabModel::kGlassThickness;
  if (s == "ignored") return SlabModel::kIgnored;
  throw CLI::ValidationError("--slab-model", "refraction, glass-thickness or ignored");
}

// Folder (all image files, sorted) or a glob on the file name (dir/*.png).
std::vector<fs::path> ListImages(const std::string& spec) {
  std::vector<fs::path> out;
  const bool is_dir = fs::is_directory(spec);
  const fs::path dir = is_dir ? fs::path(spec) : fs::path(spec).parent_path();
  const std::string pattern = is_dir ? "*" : fs::path(spec).filename().string();
  if (!fs::is_directory(dir.empty() ? "." : dir)) {
    throw std::runtime_error("--images " + spec + ": no such folder");
  }
  for (const auto& e : fs::directory_iterator(dir.empty() ? "." : dir)) {
    const std::string ext = e.path().extension().string();
    const bool image = ext == ".png" || ext == ".jpg" || ext == ".pgm" || ext == ".bmp" ||
                       ext == ".tif" || ext == ".tiff";
    if (e.is_regular_file() && image &&
        fnmatch(pattern.c_str(), e.path().filename().c_str(), 0) == 0) {
      out.push_back(e.path());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

MountingPrior PriorFrom(const TransducerFixture& t) {
  return {t.T_transducer_camera_prior->inverse() * t.T_transducer_board, t.prior_tolerance_rad};
}

// Fixtures common to both modes.
Inputs LoadFixtures(const Options& o, const std::string& mirror_arg,
                    const std::string& transducer_arg, LensModel lens) {
  Inputs in;
  const fs::path root = o.fixtures_root;
  const fs::path mirror_file = ResolveFixtureArg(root, "mirrors", mirror_arg);
  const MirrorFixtureSpec mirror = LoadMirrorFixture(mirror_file);
  const fs::path transducer_file = ResolveFixtureArg(root, "transducers", transducer_arg);
  in.transducer = LoadTransducerFixture(transducer_file);
  const fs::path mb_file = ResolveFixtureArg(root, "targets",
                                             o.mirror_board.empty() ? mirror.board_id : o.mirror_board);
  const fs::path tb_file =
      ResolveFixtureArg(root, "targets",
                        o.transducer_board.empty() ? in.transducer.board_id : o.transducer_board);
  const GridFixture mb = LoadGridFixture(mb_file), tb = LoadGridFixture(tb_file);
  in.setup = MirrorSetup{std::move(lens), mb.grid, tb.grid, mirror.spec};
  in.setup->slab = ParseSlab(o.slab);
  in.setup->min_images = o.min_images;
  if (in.transducer.T_transducer_camera_prior) in.setup->prior = PriorFrom(in.transducer);
  in.fixture_ids = {mirror.id, mb.id, tb.id, in.transducer.id};
  in.input_files = {mirror_file, transducer_file, mb_file, tb_file};
  return in;
}

// The simulated bench: the truth, the mirror poses and their renders.
ImageSource BenchSource(const Options& o, Inputs* in,
                        std::shared_ptr<MirrorBenchRenderer>* renderer) {
  const fs::path bench_file = ResolveFixtureArg(o.fixtures_root, "benches", o.bench);
  const MirrorBenchFile bench = LoadMirrorBench(bench_file);
  LensModel lens = bench.camera == "needle-paper" ? NeedlePaperCamera() : LoadCameraModel(bench.camera);
  *in = LoadFixtures(o, bench.mirror_id, bench.transducer_id, lens);
  in->input_files.push_back(bench_file);
  in->fixture_ids.push_back(bench.id);
  const MirrorRig rig = MakeBenchRig(bench, *in->setup, in->transducer);
  in->truth = rig.T_camera_transducerboard;
  const auto poses = GenerateMirrorPoses(lens, rig, bench.poses);
  std::printf("rendering %zu mirror poses of bench %s ...\n", poses.size(), bench.id.c_str());
  *renderer = std::make_shared<MirrorBenchRenderer>(lens, rig, bench.render);
  (*renderer)->Render(poses);
  ImageSource src;
  for (std::size_t i = 0; i < poses.size(); ++i) src.names.push_back("pose-" + std::to_string(i));
  auto r = *renderer;
  const std::uint64_t seed = bench.sensor_seed;
  src.load = [r, seed](std::size_t i) { return r->Image(int(i), seed * 1000 + i); };
  return src;
}

ImageSource FileSource(const Options& o, Inputs* in) {
  for (const auto* req : {&o.mirror, &o.transducer, &o.camera}) {
    if (req->empty()) {
      throw CLI::ValidationError("--images", "needs --mirror, --transducer and --camera");
    }
  }
  *in = LoadFixtures(o, o.mirror, o.transducer, LoadCameraModel(o.camera));
  in->input_files.push_back(o.camera);
  ImageSource src;
  src.files = ListImages(o.images);
  if (src.files.empty()) throw std::runtime_error("--images " + o.images + ": no image files");
  for (const auto& f : src.files) src.names.push_back(f.filename().string());
  const auto files = src.files;
  src.load = [files](std::size_t i) { return ReadImage(files[i].string()); };
  return src;
}

// Step by step: detect, label and solve each image, with advice after each.
std::vector<MirrorView> ProcessImages(const Inputs& in, const ImageSource& src, const Options& o,
                                      int* refused, MirrorPoseAdvice* advice) {
  std::vector<MirrorView> views;
  std::vector<Eigen::Vector3d> normals;
  for (std::size_t i = 0; i < src.names.size(); ++i) {
    const ImageU8 image = src.load(i);
    if (!o.save_images.empty()) WriteImage((fs::path(o.save_images) / (src.names[i] + ".png")).string(), image);
    const RawMirrorView raw =
        DetectMirrorView(image, in.setup->mirror_board, in.setup->transducer_board, src.names[i],
                         o.thorough ? DetectionEffort::kThorough : DetectionEffort::kQuick);
    const ViewOutcome out = PrepareView(*in.setup, raw);
    std::printf("[%zu/%zu] ", i + 1, src.names.size());
    if (!out.view) {
      const bool not_found = out.message.find("not found") != std::string::npos;
      std::printf("REFUSED %s%s\n", out.message.c_str(),
                  not_found && !o.thorough ? " (check focus and glare, or try --thorough-detection)" : "");
      ++*refused;
      continue;
    }
    normals.push_back(out.view->front_surface.normal);
    *advice = AdviseNextMirrorPose(normals, o.min_images);
    std::printf("%s: accepted, mirror tilt %.1f deg, transducer labelling '%s'; next: %s\n",
                src.names[i].c_str(), Deg(std::acos(std::clamp(out.view->front_surface.normal.z(), -1.0, 1.0))),
                out.view->labelling.c_str(), advice->message.c_str());
    views.push_back(*out.view);
  }
  return views;
}

void PrintCalibration(const MirrorCalibration& cal, const std::optional<RigidTransform>& truth) {
  const Eigen::Vector3d r = cal.SigmaRotationRad() * 180 / std::numbers::pi;
  const Eigen::Vector3d t = cal.SigmaTranslationMm();
  std::printf("residuals: mirror board %.3f px RMS (max %.3f), transducer board %.3f px RMS (max %.3f)\n",
              cal.direct.rms_px, cal.direct.max_px, cal.reflected.rms_px, cal.reflected.max_px);
  std::printf("1-sigma: rotation %.4f %.4f %.4f deg, translation %.3f %.3f %.3f mm; "
              "at (%.0f, %.0f, %.0f) mm: %.3f mm\n",
              r.x(), r.y(), r.z(), t.x(), t.y(), t.z(), cal.probe_camera.x(), cal.probe_camera.y(),
              cal.probe_camera.z(), cal.ProbeSigmaMm());
  double worst_mm = 0, worst_rad = 0;
  for (const auto& l : cal.leave_one_out) {
    worst_mm = std::max(worst_mm, l.change.translation_mm);
    worst_rad = std::max(worst_rad, l.change.rotation_rad);
  }
  std::printf("leave-one-image-out: largest change %.3f mm, %.4f deg\n", worst_mm, Deg(worst_rad));
  if (truth) {
    const TransformError e = CompareTransforms(cal.T_camera_transducerboard, *truth);
    std::printf("simulation truth: error %.3f mm, %.4f deg\n", e.translation_mm, Deg(e.rotation_rad));
  }
}

int Run(const Options& o, int argc, char** argv) {
  Inputs in;
  std::shared_ptr<MirrorBenchRenderer> renderer;
  const ImageSource src = o.bench.empty() ? FileSource(o, &in) : BenchSource(o, &in, &renderer);
  if (!o.save_images.empty()) fs::create_directories(o.save_images);
  int refused = 0;
  MirrorPoseAdvice advice;
  const std::vector<MirrorView> views = ProcessImages(in, src, o, &refused, &advice);
  if (refused > 0 && !o.skip_bad) {
    std::printf("%d of %zu image(s) refused (see above); nothing written. Retake or remove them, "
                "or pass --skip-bad.\n", refused, src.names.size());
    return 1;
  }
  if (int(views.size()) < o.min_images) {
    std::printf("need at least %d usable images, got %zu; nothing written\n", o.min_images,
                views.size());
    return 1;
  }
  if (!advice.enough) std::printf("warning: mirror poses spread too little: %s\n", advice.message.c_str());
  MirrorRun run;
  run.setup = &*in.setup;
  run.transducer = &in.transducer;
  run.views = views;
  run.calibration = RefineMirrorCalibration(*in.setup, views);
  run.advice = advice;
  run.truth_T_camera_transducerboard = in.truth;
  PrintCalibration(run.calibration, in.truth);
  ProvenanceRequest req;
  req.tool = "cal-mirror";
  req.operator_name = o.operator_name;
  req.inputs = in.input_files;
  req.inputs.insert(req.inputs.end(), src.files.begin(), src.files.end());
  req.fixture_ids = in.fixture_ids;
  req.command_line = CommandLine(argc, argv);
  run.provenance = MakeProvenance(req);
  try {
    WriteDocument(o.output, MakeMirrorDocument(run), {.force = o.force});
  } catch (const FileExistsError& e) {
    std::printf("%s exists; nothing written (pass --force to replace it, the old file is kept as a "
                "backup)\n", o.output.c_str());
    return 1;
  }
  std::printf("wrote %s\n", o.output.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cal-mirror: camera-to-transducer calibration with a mirror (needle paper)"};
  Options o;
  auto* images = app.add_option("--images", o.images, "image folder, or a glob such as dir/*.png");
  auto* bench = app.add_option("--bench", o.bench, "simulated bench file or id (fixtures/benches)");
  images->excludes(bench);
  app.add_option("--mirror", o.mirror, "mirror fixture file or id (fixtures/mirrors)");
  app.add_option("--mirror-board", o.mirror_board, "mirror board fixture (default: the mirror's)");
  app.add_option("--transducer", o.transducer,
                 "transducer fixture (fixtures/transducers): board pose, camera mount prior");
  app.add_option("--transducer-board", o.transducer_board,
                 "transducer board fixture (default: the transducer's)");
  app.add_option("--camera", o.camera, "camera-intrinsics calibration document");
  app.add_option("-o,--output", o.output, "calibration document to write")->required();
  app.add_flag("--force", o.force, "replace an existing output (keeps a backup)");
  app.add_flag("--thorough-detection", o.thorough,
               "fall back to OpenCV's exhaustive chessboard search (slow) when the quick one fails");
  app.add_flag("--skip-bad", o.skip_bad, "solve with the usable images when some are refused");
  app.add_option("--slab-model", o.slab, "refraction (default), glass-thickness or ignored");
  app.add_option("--min-images", o.min_images, "fewest usable images to solve (default 3)")
      ->check(CLI::Range(2, 1000));
  app.add_option("--save-images", o.save_images, "also save the processed images (PNG) here");
  app.add_option("--operator", o.operator_name, "who ran the calibration (provenance)");
  app.add_option("--fixtures", o.fixtures_root, "fixtures root folder");
  CLI11_PARSE(app, argc, argv);
  if (o.images.empty() && o.bench.empty()) {
    std::cerr << "cal-mirror: give --images or --bench\n";
    return 2;
  }
  try {
    return Run(o, argc, argv);
  } catch (const std::invalid_argument& e) {
    std::cerr << "cal-mirror: " << e.what() << "; nothing written\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "cal-mirror: " << e.what() << "\n";
    return 2;
  }
}
