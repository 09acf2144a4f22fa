// Stage 2: mirror-based camera-to-transducer calibration on the simulated
// mirror bench (back-silvered 2 mm glass), scored against the bench truth.
#include <fstream>

#include "apps/calbench-session/session.h"
#include "apps/calbench-session/tools.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"

namespace calbench::session {
namespace {

constexpr char kBench[] = "mirror-sim";

RigidTransform MatrixFromJson(const nlohmann::json& rows) {
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = rows.at(std::size_t(r)).at(std::size_t(c)).get<double>();
  return RigidTransform::FromMatrix(M);
}

}  // namespace

StageResult RunMirrorStage(const Context& ctx) {
  StageResult result;
  const auto dir = ctx.out_dir / "camera-to-transducer";
  std::filesystem::create_directories(dir);
  const auto doc_path = dir / "camera-to-transducer.json";
  const ToolRun run = RunTool("cal-mirror",
                              {"--bench", kBench, "--fixtures", ctx.fixtures_dir.string(), "-o",
                               doc_path.string(), "--save-images", (dir / "images").string(),
                               "--operator", ctx.operator_name},
                              dir / "cal-mirror.log");
  result.files.push_back(run.log);
  if (run.exit_code != 0) {
    result.ok = false;
    result.lines.push_back("cal-mirror failed (exit " + std::to_string(run.exit_code) + "), see " +
                           run.log.string());
    return result;
  }
  result.files.push_back(doc_path);
  const CalibrationDocument doc = ReadDocument(doc_path);
  const NamedTransform* solved = doc.FindTransform("T_camera_transducer");
  if (!solved) throw std::runtime_error(doc_path.string() + ": no T_camera_transducer");
  const auto bench = ReadJsonFile((ctx.fixtures_dir / "benches" / (std::string(kBench) + ".json")).string());
  const RigidTransform truth = MatrixFromJson(bench.at("T_transducer_camera")).inverse();
  const TransformError e = CompareTransforms(solved->transform, truth);
  const double deg = e.rotation_rad * 180.0 / 3.14159265358979323846;
  result.numbers["error_mm"] = e.translation_mm;
  result.numbers["error_deg"] = deg;
  char line[200];
  std::snprintf(line, sizeof line,
                "T_camera_transducer vs bench truth: %.3f mm, %.4f deg (back-silvered 2 mm glass, "
                "refraction-aware mirror model)",
                e.translation_mm, deg);
  result.lines.push_back(line);
  // Issue 5's accuracy goal for the median over seeds: < 0.4 mm, < 0.2 deg.
  result.ok = e.translation_mm < 0.4 && deg < 0.2;
  return result;
}

}  // namespace calbench::session
