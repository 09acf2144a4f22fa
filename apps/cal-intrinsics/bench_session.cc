#include "bench_session.h"

#include <fmt/core.h>

#include <cmath>
#include <cstdio>
#include <istream>
#include <string>
#include <vector>

#include "libcal/camera/opencv_api.h"
#include "libcal/intrinsics/mrcal_solver.h"
#include "libcal/intrinsics/uncertainty.h"
#include "rigs/camera/pose_generator.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench {
namespace {

constexpr int kCoverCols = 6, kCoverRows = 4;

TargetPattern PatternFor(const CalibrationTarget& t) {
  if (const auto* c = std::get_if<ChessboardSpec>(&t.spec)) {
    return ChessboardPattern{c->cols, c->rows, c->spacing_mm, c->spacing_mm};
  }
  const auto& g = std::get<AprilGridSpec>(t.spec);
  AprilGridPattern p;
  p.tag_cols = g.tags_x;
  p.tag_rows = g.tags_y;
  p.tag_size_mm = g.tag_size_mm;
  p.tag_spacing_ratio = g.spacing_ratio;
  p.first_id = g.first_id;
  return p;
}

// Where the operator should put the board: the image region of its centre
// and its tilt, in words.
std::string Instruction(const LensModel& cam, const CalibrationTarget& t, const RigidTransform& T) {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : t.points) centre += p;
  const Eigen::Vector2d q = cam.Project(T * (centre / double(t.points.size())));
  const char* col[] = {"left", "centre", "right"};
  const char* row[] = {"top", "middle", "bottom"};
  const int c = std::clamp(int(3 * q.x() / cam.imager().width), 0, 2);
  const int r = std::clamp(int(3 * q.y() / cam.imager().height), 0, 2);
  return fmt::format("board centre at {} {}, tilted {:.0f} deg, {:.0f} mm away", row[r], col[c],
                     TiltAngle(T) * 180 / M_PI, T.translation().norm());
}

void Cover(const BoardDetection& d, std::vector<int>* cells) {
  for (std::size_t i = 0; i < d.pixels.size(); ++i) {
    if (!d.IsValid(i)) continue;
    const int c = std::clamp(int(kCoverCols * d.pixels[i].x() / d.imager.width), 0, kCoverCols - 1);
    const int r = std::clamp(int(kCoverRows * d.pixels[i].y() / d.imager.height), 0, kCoverRows - 1);
    ++(*cells)[std::size_t(r * kCoverCols + c)];
  }
}

double PrintCoverage(const std::vector<int>& cells) {
  int covered = 0;
  for (int r = 0; r < kCoverRows; ++r) {
    std::string line = "    |";
    for (int c = 0; c < kCoverCols; ++c) {
      const int n = cells[std::size_t(r * kCoverCols + c)];
      covered += n > 0;
      line += n == 0 ? " . " : n < 50 ? " o " : " # ";
    }
    fmt::print("{}|\n", line);
  }
  return double(covered) / double(cells.size());
}

// Mean motion of the corners both views saw; large if they share none.
double MeanMotion(const BoardDetection& a, const BoardDetection& b) {
  double sum = 0;
  int n = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    if (!a.IsValid(i) || !b.IsValid(i)) continue;
    sum += (a.pixels[i] - b.pixels[i]).norm();
    ++n;
  }
  return n ? sum / n : 1e9;
}

std::optional<BoardDetection> Detect(const ImageU8& image, const CalibrationTarget& t) {
  if (const auto* c = std::get_if<ChessboardSpec>(&t.spec)) return DetectChessboard(image, *c, {.quick_locator = true});
  return DetectAprilGrid(image, std::get<AprilGridSpec>(t.spec));
}

// The judging half of a session, whoever shows the board: rejects blurred,
// target-less and duplicate views, keeps the rest, shows coverage and
// progress, and says when the uncertainty target is reached.
class BenchProgress {
 public:
  BenchProgress(const CalibrationTarget& target, ImagerSize imager, const IntrinsicsOptions& solve,
                const BenchOptions& options)
      : problem_{target, imager, {}}, solve_(solve), options_(options),
        cells_(kCoverCols * kCoverRows, 0) {}

  // Judges one view; true once the target is reached.
  bool Offer(const ImageU8& image, const std::string& name) {
    const double sharpness = SharpnessScore(image);
    if (first_sharpness_ > 0 && sharpness < options_.blur_fraction * first_sharpness_) {
      fmt::print("    rejected: blurred (sharpness {:.0f}, first view {:.0f}); hold still\n", sharpness, first_sharpness_);
      return false;
    }
    auto d = Detect(image, problem_.target);
    if (!d) {
      fmt::print("    target not found; bring it fully into view\n");
      return false;
    }
    for (const auto& v : problem_.views) {
      if (MeanMotion(v.detection, *d) < options_.duplicate_px) {
        fmt::print("    rejected: nearly the same as an earlier view; move or tilt the board\n");
        return false;
      }
    }
    if (first_sharpness_ == 0) first_sharpness_ = sharpness;
    problem_.views.push_back({name, *d});
    Cover(*d, &cells_);
    fmt::print("    accepted: {} corners; coverage:\n", d->NumValid());
    const double coverage = PrintCoverage(cells_);
    if (int(problem_.views.size()) < options_.min_views) return false;
    const IntrinsicsSolution s = SolveIntrinsicsMrcal(problem_, solve_);
    const double centre = WorstDirectionSigma(ProjectionCovariance(
        s, {(problem_.imager.width - 1) / 2.0, (problem_.imager.height - 1) / 2.0}));
    fmt::print("    progress: {} views, RMS {:.3f} px, centre uncertainty {:.3f} px (target {:.3f}), coverage {:.0f}%\n",
               problem_.views.size(), s.rms_px, centre, options_.target_sigma_px, 100 * coverage);
    if (centre < options_.target_sigma_px && coverage >= options_.min_coverage) {
      fmt::print("    target reached: done\n");
      return true;
    }
    return false;
  }

  std::size_t accepted() const { return problem_.views.size(); }
  const IntrinsicsProblem& problem() const { return problem_; }

 private:
  IntrinsicsProblem problem_;
  IntrinsicsOptions solve_;
  BenchOptions options_;
  std::vector<int> cells_;
  double first_sharpness_ = 0;
};

}  // namespace

IntrinsicsProblem RunSimulatedBench(const CalibrationTarget& target, const IntrinsicsOptions& solve,
                                    const BenchOptions& options) {
  SimulatedCamera cam("bench-twin", NeedlePaperCamera());
  const TargetPattern pattern = PatternFor(target);
  PoseGeneratorOptions po;
  po.num_poses = options.max_views;
  po.seed = options.seed;
  po.view_from_plus_z = std::holds_alternative<AprilGridPattern>(pattern);
  BenchProgress progress(target, cam.imager(), solve, options);
  int shown = 0;
  const std::vector<RigidTransform> poses = GeneratePoses(cam.model(), pattern, po);
  const RenderOptions sharp = cam.options();
  RigidTransform last_accepted;
  bool duplicate_injected = false, blur_injected = false;
  for (std::size_t next = 0; next < poses.size();) {
    const int accepted = int(progress.accepted());
    RigidTransform T;
    bool defocused = false;
    const char* mistake = nullptr;
    if (!duplicate_injected && options.inject_duplicate_after > 0 && accepted == options.inject_duplicate_after) {
      duplicate_injected = true;
      T = last_accepted;
      mistake = "shows the previous pose again";
    } else if (!blur_injected && options.inject_blur_after > 0 && accepted == options.inject_blur_after) {
      blur_injected = true;
      T = poses[next];
      defocused = true;
      mistake = "shows the next pose out of focus";
    } else {
      T = poses[next++];
    }
    ++shown;
    fmt::print("\n[{}] please show: {}\n", shown, Instruction(cam.model(), target, T));
    if (mistake) fmt::print("    (simulated operator {})\n", mistake);
    Scene scene;
    scene.AddTarget(pattern, T);
    cam.SetScene(scene);
    if (defocused) {
      RenderOptions blurred = sharp;
      blurred.blur_sigma_px = options.inject_blur_sigma_px;
      cam.SetOptions(blurred);
    }
    const ImageU8 image = cam.ApplySensor(cam.RenderIrradiance(), options.seed * 1000 + std::uint64_t(shown));
    if (defocused) cam.SetOptions(sharp);
    const std::size_t before = progress.accepted();
    const bool done = progress.Offer(image, "bench-" + std::to_string(shown));
    if (progress.accepted() > before) last_accepted = T;
    if (done) return progress.problem();
  }
  fmt::print("\npose list exhausted before the target was reached\n");
  return progress.problem();
}

IntrinsicsProblem RunCameraBench(Camera& camera, const CalibrationTarget& target,
                                 const IntrinsicsOptions& solve, const BenchOptions& options,
                                 double nominal_focal_px, std::istream& operator_input) {
  const ImagerSize im = camera.imager();
  // Instructions only: where to hold the board, from a nominal pinhole.
  const LensModel nominal("LENSMODEL_PINHOLE",
                          {nominal_focal_px, nominal_focal_px, (im.width - 1) / 2.0, (im.height - 1) / 2.0}, im);
  const TargetPattern pattern = PatternFor(target);
  PoseGeneratorOptions po;
  po.num_poses = options.max_views;
  po.seed = options.seed;
  BenchProgress progress(target, im, solve, options);
  int shown = 0;
  for (const RigidTransform& T : GeneratePoses(nominal, pattern, po)) {
    ++shown;
    fmt::print("\n[{}] please show: {}\n    Enter = grab, q = stop: ", shown, Instruction(nominal, target, T));
    std::fflush(stdout);
    std::string answer;
    if (!std::getline(operator_input, answer) || answer == "q") {
      fmt::print("\nstopped by the operator\n");
      return progress.problem();
    }
    const Frame frame = camera.Grab();
    if (frame.image.width != im.width || frame.image.height != im.height) {
      throw IntrinsicsError(camera.id() + " delivered a " + std::to_string(frame.image.width) + "x" +
                            std::to_string(frame.image.height) + " frame, not the " +
                            std::to_string(im.width) + "x" + std::to_string(im.height) + " it reported");
    }
    if (progress.Offer(frame.image, camera.id() + "-" + std::to_string(shown))) return progress.problem();
  }
  fmt::print("\npose list exhausted before the target was reached\n");
  return progress.problem();
}

}  // namespace calbench
