// Stage 1: camera intrinsics session. Renders a calibration set of the
// needle paper's camera looking at the 10x7 30 mm board, writes the images
// and the ground truth (true model, true board poses, true corner pixels).
#include <algorithm>
#include <fstream>

#include "apps/calbench-session/session.h"
#include "apps/calbench-session/sim_targets.h"
#include "apps/calbench-session/tools.h"
#include "libcal/camera/lens_model.h"
#include "libcal/camera/opencv_api.h"
#include "libcal/intrinsics/uncertainty.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/fixtures.h"
#include "rigs/camera/pose_generator.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench::session {
namespace {

constexpr int kNumViews = 25;
constexpr char kTargetId[] = "chessboard-10x7-30mm";

nlohmann::json ModelJson(const LensModel& m) {
  return {{"lensmodel", m.name()},
          {"intrinsics", m.intrinsics()},
          {"imager_size", {m.imager().width, m.imager().height}}};
}

nlohmann::json PoseJson(const RigidTransform& T) {
  nlohmann::json rows = nlohmann::json::array();
  const Eigen::Matrix4d M = T.matrix();
  for (int r = 0; r < 4; ++r) rows.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
  return rows;
}

// The valid-intrinsics region asked of cal-intrinsics: where 3 sigma of the
// projection stays under 0.1 px.
constexpr double kValidRegionSigmaPx = 0.1 / 3;

// Runs cal-intrinsics on the rendered images and scores its document
// against the true lens model.
void CalibrateAndScore(const Context& ctx, const std::filesystem::path& dir,
                       const LensModel& truth, StageResult* result) {
  const auto doc_path = dir / "camera-intrinsics.json";
  const ToolRun run = RunTool(
      "cal-intrinsics",
      {"--target", (ctx.fixtures_dir / "targets" / (std::string(kTargetId) + ".json")).string(),
       "--images", (dir / "images").string(), "--lensmodel", truth.name(), "-o",
       doc_path.string(), "--cameramodel", (dir / "camera.cameramodel").string(),
       "--opencv-yaml", (dir / "camera-opencv.yaml").string(), "--ros-yaml",
       (dir / "camera-ros.yaml").string(), "--report", (dir / "report").string(),
       "--cross-check", "--skip-regularization",
       "--valid-region-threshold",
       std::to_string(kValidRegionSigmaPx)},
      dir / "cal-intrinsics.log");
  result->files.push_back(run.log);
  if (run.exit_code != 0) {
    result->failures.push_back("cal-intrinsics failed (exit " + std::to_string(run.exit_code) +
                            "), see " + run.log.string());
    return;
  }
  result->files.push_back(doc_path);
  const CalibrationDocument doc = ReadDocument(doc_path);
  const CameraRecord& cam = doc.cameras.at(0);
  const LensModel solved(cam.lensmodel, cam.intrinsics, {cam.imager_size[0], cam.imager_size[1]});
  const char* names[] = {"fx", "fy", "cx", "cy"};
  std::string line = "intrinsics (solved - true):";
  for (int i = 0; i < 4; ++i) {
    const double err = solved.intrinsics()[std::size_t(i)] - truth.intrinsics()[std::size_t(i)];
    line += std::string(" ") + names[i] + " " + Fixed(err, 3) + " px";
    result->numbers["intrinsics_error_px"][names[i]] = err;
  }
  result->lines.push_back(line);
  // As mrcal-show-projection-diff: the implied rotation between the two
  // models' camera frames is fitted out, because an error in cx trades off
  // against the board poses' rotation and is not a projection error. The
  // grid is the one of the document's projection-uncertainty map, so every
  // cell's error can be judged against its own reported sigma.
  const auto& grid = doc.results.at("uncertainty").at("grid");
  const int cols = grid.at("cols").get<int>(), rows = grid.at("rows").get<int>();
  const auto sigma = grid.at("sigma_px").get<std::vector<double>>();
  const ProjectionDiff diff = CompareProjections(truth, solved, cols, rows, {}, 0, true);
  int within_3_sigma = 0;
  for (std::size_t i = 0; i < sigma.size() && i < diff.diff_px.size(); ++i) {
    within_3_sigma += diff.diff_px[i] < 3 * sigma[i];
  }
  const double fraction = double(within_3_sigma) / double(sigma.size());
  result->numbers["projection_diff_rms_px"] = diff.rms_px;
  result->numbers["projection_diff_max_px"] = diff.max_px;
  result->numbers["cells_within_3_sigma"] = fraction;
  result->numbers["rms_px"] = cam.rms_px;
  result->lines.push_back("reprojection RMS " + Fixed(cam.rms_px, 3) +
                          " px; projection difference to the true lens over the whole imager "
                          "(implied rotation fitted out): RMS " +
                          Fixed(diff.rms_px, 3) + " px, max " + Fixed(diff.max_px, 3) + " px; " +
                          Fixed(100 * fraction, 1) +
                          " % of the imager within 3 sigma of the reported uncertainty");
  // Over the valid region (reported sigma < 0.1 / 3 px) the projection
  // difference must be below 0.1 px: a 3-sigma claim there.
  std::vector<std::uint8_t> valid(sigma.size());
  for (std::size_t i = 0; i < sigma.size(); ++i) valid[i] = sigma[i] < kValidRegionSigmaPx;
  const double valid_fraction =
      double(std::count(valid.begin(), valid.end(), 1)) / double(std::max<std::size_t>(1, valid.size()));
  const ProjectionDiff in_region = CompareProjections(truth, solved, cols, rows, valid, 0, true);
  result->numbers["valid_region_fraction"] = valid_fraction;
  result->numbers["valid_region_diff_max_px"] = in_region.max_px;
  result->lines.push_back("valid region (projection sigma < " + Fixed(kValidRegionSigmaPx, 3) + " px): " +
                          Fixed(100 * valid_fraction, 1) + " % of the imager, projection difference there max " +
                          Fixed(in_region.max_px, 3) + " px (goal < 0.1 px)");
  // The solved lens must be as good as it claims: its error within 3 sigma
  // of its own projection uncertainty (99.7 % for Gaussian errors; 99 %
  // leaves room for a few grid cells), and under 0.1 px where it claims
  // 0.033 px.
  result->goals.push_back({"imager share where the projection difference is within 3 sigma of the "
                           "reported uncertainty", "%", 100 * fraction, Goal::Bound::kAtLeast, 99});
  result->goals.push_back({"valid-region share of the imager", "%", 100 * valid_fraction,
                           Goal::Bound::kAbove, 0});
  result->goals.push_back({"projection difference in the valid region, max", "px", in_region.max_px,
                           Goal::Bound::kBelow, 0.1});
}

}  // namespace

StageResult RunCameraSessionStage(const Context& ctx) {
  StageResult result;
  const auto dir = ctx.out_dir / "camera-intrinsics";
  std::filesystem::create_directories(dir / "images");
  const Target target = LoadTargetById(ctx.fixtures_dir, kTargetId);
  const TargetPattern pattern = ToPattern(target);

  const LensModel truth = NeedlePaperCamera();
  RenderOptions render;
  render.read_noise_sigma = 2.0;
  render.seed = ctx.seed;
  SimulatedCamera camera("sim-needle-camera", truth, render);
  PoseGeneratorOptions poses_options;
  poses_options.num_poses = kNumViews;
  poses_options.seed = ctx.seed;
  const auto poses = GeneratePoses(truth, pattern, poses_options);

  nlohmann::json gt;
  gt["units"] = {{"length", "mm"}, {"angle", "rad"}, {"pixel", "px, centres at integers"}};
  gt["camera"] = ModelJson(truth);
  gt["target"] = kTargetId;
  gt["views"] = nlohmann::json::array();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    Scene scene;
    scene.AddTarget(pattern, poses[i]);
    camera.SetScene(scene);
    const Frame frame = camera.Grab();
    char name[32];
    std::snprintf(name, sizeof name, "view-%02zu.png", i);
    WriteImage((dir / "images" / name).string(), frame.image);
    nlohmann::json view;
    view["image"] = std::string("images/") + name;
    view["T_camera_board"] = PoseJson(poses[i]);
    nlohmann::json corners = nlohmann::json::array();
    for (const CornerView& c : camera.TrueCorners(0).direct) {
      corners.push_back({c.pixel.x(), c.pixel.y(), c.visible});
    }
    view["true_corners_px"] = corners;
    gt["views"].push_back(view);
  }
  std::ofstream(dir / "ground-truth.json") << gt.dump(1) << "\n";
  result.files.push_back(dir / "ground-truth.json");
  result.lines.push_back("rendered " + std::to_string(poses.size()) + " views of " + kTargetId +
                         " through the needle paper's camera (LENSMODEL_OPENCV5, 1288x964), "
                         "noise sigma 2 grey levels");
  result.numbers["views"] = poses.size();
  result.seeds = {{"poses", poses_options.seed}, {"sensor_noise", render.seed}};
  CalibrateAndScore(ctx, dir, truth, &result);
  return result;
}

}  // namespace calbench::session
