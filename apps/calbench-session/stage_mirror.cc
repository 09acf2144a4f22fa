// Stage 2: mirror-based camera-to-transducer calibration on the simulated
// mirror bench (back-silvered 2 mm glass), scored against the bench truth.
// It chains stage 1: the calibration uses the camera model stage 1
// calibrated (the bench still renders with its true camera), so the result
// inherits the camera's error and its covariance the camera's uncertainty.
#include <cmath>
#include <cstdio>
#include <optional>

#include "apps/cal-mirror/inputs.h"
#include "apps/calbench-session/seeds.h"
#include "apps/calbench-session/session.h"
#include "apps/calbench-session/tools.h"
#include "libcal/io/calibration_document.h"

namespace calbench::session {
namespace {

constexpr char kBench[] = "mirror-sim";

double Norm3(const nlohmann::json& v) {
  return std::hypot(v.at(0).get<double>(), v.at(1).get<double>(), v.at(2).get<double>());
}

// The camera-uncertainty share and the error with and without the given
// camera, from cal-mirror's results.
void ReportInheritedError(const nlohmann::json& results, StageResult* result) {
  const double total = results.at("probe_sigma").get<double>();
  double camera = 0;
  for (const auto& term : results.at("error_budget")) {
    if (term.at("source") == "camera intrinsics") camera = term.at("probe_sigma").get<double>();
  }
  result->numbers["probe_sigma_mm"] = total;
  result->numbers["probe_sigma_camera_mm"] = camera;
  result->lines.push_back("error budget at the probe point: total 1-sigma " + Fixed(total, 3) +
                          " mm, of which the camera's intrinsics uncertainty " + Fixed(camera, 3) +
                          " mm (" + Fixed(total > 0 ? 100 * camera * camera / total / total : 0, 2) +
                          " % of the variance)");
  const auto& sim = results.at("simulation");
  const double with = sim.at("translation_error").get<double>();
  result->numbers["board_error_mm"] = with;
  result->numbers["board_error_sigmas"] = std::sqrt(sim.at("mahalanobis2").get<double>());
  result->numbers["board_error_sigmas_without_camera"] =
      std::sqrt(sim.at("mahalanobis2_without_camera").get<double>());
  std::string line = "T_camera_transducerboard error vs truth " + Fixed(with, 3) + " mm: " +
                     Fixed(std::sqrt(sim.at("mahalanobis2").get<double>()), 1) +
                     " sigma of the total covariance, " +
                     Fixed(std::sqrt(sim.at("mahalanobis2_without_camera").get<double>()), 1) +
                     " without the camera's term";
  if (sim.contains("with_true_camera")) {
    const double without = sim.at("with_true_camera").at("translation_error").get<double>();
    result->numbers["board_error_true_camera_mm"] = without;
    line += "; the same images solved with the bench's true camera: " + Fixed(without, 3) +
            " mm (inherited from stage 1: " + Fixed(with - without, 3) + " mm)";
  }
  result->lines.push_back(line);
}

}  // namespace

std::optional<std::filesystem::path> ChainedCamera(const Context& ctx) {
  const auto doc = ctx.out_dir / "camera-intrinsics" / "camera-intrinsics.json";
  if (std::filesystem::is_regular_file(doc)) return doc;
  return std::nullopt;
}

StageResult RunMirrorStage(const Context& ctx) {
  StageResult result;
  const auto dir = ctx.out_dir / "camera-to-transducer";
  std::filesystem::create_directories(dir);
  // The bench as run: the shipped one with its seeds from --seed.
  const auto bench_file =
      WriteSeededBench(ctx.fixtures_dir / "benches" / (std::string(kBench) + ".json"),
                       dir / (std::string(kBench) + ".json"), ctx.seed, &result.seeds);
  result.files.push_back(bench_file);
  const auto doc_path = dir / "camera-to-transducer.json";
  std::vector<std::string> args = {"--bench", bench_file.string(), "--fixtures", ctx.fixtures_dir.string(),
                                   "-o", doc_path.string(), "--save-images", (dir / "images").string(),
                                   "--operator", ctx.operator_name, "--report", (dir / "report").string()};
  const auto camera = ChainedCamera(ctx);
  if (camera) {
    args.insert(args.end(), {"--camera", camera->string()});
    result.lines.push_back("camera model: stage 1's calibration " + camera->string() +
                           " (the bench renders with its true camera)");
  } else {
    result.lines.push_back("camera model: the bench's true camera");
    result.warnings.push_back("stage 1 (camera-intrinsics) did not run or wrote no calibration in "
                              "this session: the mirror calibration used the bench's true camera, "
                              "so no camera error is inherited and none is in the covariance");
  }
  const ToolRun run = RunTool("cal-mirror", args, dir / "cal-mirror.log");
  result.files.push_back(run.log);
  if (run.exit_code != 0) {
    result.failures.push_back("cal-mirror failed (exit " + std::to_string(run.exit_code) +
                              "), see " + run.log.string());
    return result;
  }
  result.files.push_back(doc_path);
  result.files.push_back(dir / "report" / "index.html");
  const CalibrationDocument doc = ReadDocument(doc_path);
  const NamedTransform* solved = doc.FindTransform("T_camera_transducer");
  if (!solved) throw std::runtime_error(doc_path.string() + ": no T_camera_transducer");
  // The truth from the same loader cal-mirror uses.
  const RigidTransform truth = LoadMirrorBench(bench_file).T_transducer_camera.inverse();
  const TransformError e = CompareTransforms(solved->transform, truth);
  const double deg = e.rotation_rad * 180.0 / 3.14159265358979323846;
  result.numbers["error_mm"] = e.translation_mm;
  result.numbers["error_deg"] = deg;
  // Issue 5's accuracy goal (for the median over seeds): < 0.4 mm, < 0.2 deg.
  result.goals.push_back({"T_camera_transducer translation error vs bench truth", "mm",
                          e.translation_mm, Goal::Bound::kBelow, 0.4});
  result.goals.push_back({"T_camera_transducer rotation error vs bench truth", "deg", deg,
                          Goal::Bound::kBelow, 0.2});
  // Honest goals: the error must also lie within what the result claims
  // (3 x the RMS 3-D 1-sigma of all sources, camera included).
  const double sigma_mm = Norm3(doc.results.at("sigma_translation"));
  const double board_error_mm = doc.results.at("simulation").at("translation_error").get<double>();
  result.numbers["sigma_translation_mm"] = sigma_mm;
  result.goals.push_back({"T_camera_transducerboard translation error / its reported 1-sigma (all "
                          "sources)", "sigma", board_error_mm / sigma_mm, Goal::Bound::kBelow, 3});
  ReportInheritedError(doc.results, &result);
  result.lines.push_back("back-silvered 2 mm glass, refraction-aware mirror model");
  // cal-mirror's own warnings (e.g. mirror poses spread less than advised)
  // are the stage's: shown in the report, not dropped.
  if (doc.results.contains("warnings")) {
    for (const auto& w : doc.results.at("warnings")) result.warnings.push_back("cal-mirror: " + w.get<std::string>());
  }
  return result;
}

}  // namespace calbench::session
