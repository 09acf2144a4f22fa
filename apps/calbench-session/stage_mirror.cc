// Stage 2: mirror-based camera-to-transducer calibration on the simulated
// mirror bench (back-silvered 2 mm glass), scored against the bench truth.
#include <cstdio>

#include "apps/cal-mirror/inputs.h"
#include "apps/calbench-session/seeds.h"
#include "apps/calbench-session/session.h"
#include "apps/calbench-session/tools.h"
#include "libcal/io/calibration_document.h"

namespace calbench::session {
namespace {

constexpr char kBench[] = "mirror-sim";

}  // namespace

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
  const ToolRun run = RunTool("cal-mirror",
                              {"--bench", bench_file.string(), "--fixtures", ctx.fixtures_dir.string(),
                               "-o", doc_path.string(), "--save-images", (dir / "images").string(),
                               "--operator", ctx.operator_name},
                              dir / "cal-mirror.log");
  result.files.push_back(run.log);
  if (run.exit_code != 0) {
    result.failures.push_back("cal-mirror failed (exit " + std::to_string(run.exit_code) +
                              "), see " + run.log.string());
    return result;
  }
  result.files.push_back(doc_path);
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
  result.lines.push_back("back-silvered 2 mm glass, refraction-aware mirror model");
  // cal-mirror's own warnings (e.g. mirror poses spread less than advised)
  // are the stage's: shown in the report, not dropped.
  if (doc.results.contains("warnings")) {
    for (const auto& w : doc.results.at("warnings")) result.warnings.push_back("cal-mirror: " + w.get<std::string>());
  }
  return result;
}

}  // namespace calbench::session
