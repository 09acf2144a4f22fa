// Stages: the closed-chain accuracy protocols (issue 15), after the
// calibration stages. Each runs `eval-chain run` on a seeded copy of its
// simulated bench with the calibration documents this session's earlier
// stages wrote (never the twin's truth), and reports the protocol's figures
// and its error budget beside the measured error, scored against the twin's
// truth (the run's truth.json).
//
// A document is valid for a chain bench only if it was calibrated on the
// same physical thing: the camera stage's true lens, the mirror bench's
// true mount, the wedge bench's true image-to-transducer, the marker bench's
// marker. The stage checks this from the benches' truth and fails, saying
// which, when they differ: it never runs on with a document that does not
// belong to the bench.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>

#include <Eigen/Cholesky>

#include "apps/cal-mirror/inputs.h"
#include "apps/calbench-session/seeds.h"
#include "apps/calbench-session/session.h"
#include "apps/calbench-session/tools.h"
#include "libcal/camera/lens_model.h"
#include "libcal/chain/robot_chain.h"
#include "libcal/chain/statistics.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"
#include "rigs/protocol/needle_bench.h"

namespace calbench::session {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A document an earlier stage of this session writes.
struct EarlierDocument {
  const char* option;  // eval-chain run's option
  const char* stage;   // the stage that writes it
  fs::path file;       // where, in this session's folder
};

EarlierDocument CameraDocument(const Context& ctx) {
  return {"--camera", "camera-intrinsics", ctx.out_dir / "camera-intrinsics" / "camera-intrinsics.json"};
}
EarlierDocument MountDocument(const Context& ctx) {
  return {"--camera-to-transducer", "camera-to-transducer",
          ctx.out_dir / "camera-to-transducer" / "camera-to-transducer.json"};
}
EarlierDocument ImageDocument(const Context& ctx) {
  return {"--image-to-transducer", "image-to-transducer",
          ctx.out_dir / "image-to-transducer" / "image-to-transducer.json"};
}

EarlierDocument MarkerDocument(const Context& ctx) {
  return {"--marker-shape", "marker-shape", ctx.out_dir / "marker-shape" / "marker-shape.json"};
}

struct ChainStageSpec {
  std::string protocol;  // eval-chain's --protocol
  std::string bench;     // fixtures/benches/<bench>.json
  std::function<std::vector<EarlierDocument>(const Context&)> documents;
  // Failures when the bench's truth differs from what the documents were
  // calibrated on (bench: the seeded copy).
  std::function<std::vector<std::string>(const Context&, const fs::path& bench)> check_bench;
  // The protocol's figures against the twin's truth: lines, numbers, goals.
  std::function<void(const CalibrationDocument& evaluation, const json& truth, StageResult*)> score;
};

// ---- is a document valid for the chain bench ----------------------------------

constexpr double kSameMm = 1e-6, kSameRad = 1e-9;

std::string Describe(const LensModel& m) {
  std::string s = m.name() + " " + std::to_string(m.imager().width) + "x" + std::to_string(m.imager().height) + " [";
  for (size_t i = 0; i < m.intrinsics().size(); ++i) s += (i ? " " : "") + Fixed(m.intrinsics()[i], 4);
  return s + "]";
}

bool SameLens(const LensModel& a, const LensModel& b) {
  if (a.name() != b.name() || a.imager().width != b.imager().width || a.imager().height != b.imager().height ||
      a.intrinsics().size() != b.intrinsics().size())
    return false;
  for (size_t i = 0; i < a.intrinsics().size(); ++i)
    if (std::abs(a.intrinsics()[i] - b.intrinsics()[i]) > 1e-9 * (1 + std::abs(a.intrinsics()[i]))) return false;
  return true;
}

// The camera stage's true lens, from its ground truth.
LensModel CameraStageTruth(const Context& ctx) {
  const json gt = ReadJsonFile((ctx.out_dir / "camera-intrinsics" / "ground-truth.json").string()).at("camera");
  const json size = gt.at("imager_size");
  return LensModel(gt.at("lensmodel").get<std::string>(), gt.at("intrinsics").get<std::vector<double>>(),
                   {size.at(0).get<int>(), size.at(1).get<int>()});
}

// The needle benches' camera and mount against the camera and mirror
// stages' truth.
std::vector<std::string> CheckNeedleCamera(const Context& ctx, const fs::path& bench) {
  std::vector<std::string> failures;
  const rigs::NeedleCameraBench b = rigs::ReadNeedleCameraBench(ReadJsonFile(bench.string()), bench.string());
  const LensModel camera = CameraStageTruth(ctx);
  if (!SameLens(b.true_lens, camera))
    failures.push_back(bench.string() + ": its true camera (" + Describe(b.true_lens) +
                       ") is not the one the camera-intrinsics stage calibrated (" + Describe(camera) +
                       "): that document does not apply to this bench; make the bench's needle_camera.camera the "
                       "camera stage's");
  const fs::path mirror = ctx.out_dir / "camera-to-transducer" / "mirror-sim.json";
  const TransformError e = CompareTransforms(b.T_transducer_camera, LoadMirrorBench(mirror).T_transducer_camera);
  if (e.translation_mm > kSameMm || e.rotation_rad > kSameRad)
    failures.push_back(bench.string() + ": its true camera mount T_transducer_camera differs from " + mirror.string() +
                       "'s (by " + Fixed(e.translation_mm, 3) + " mm, " + Fixed(e.rotation_rad * 180 / std::numbers::pi, 3) +
                       " deg), on which the camera-to-transducer document was calibrated: it does not apply; make "
                       "the two mounts the same");
  return failures;
}

// The stage-steps bench's probe and scanner against the wedge bench's: the
// image-to-transducer document is the probe's as built.
std::vector<std::string> CheckProbe(const Context& ctx, const fs::path& bench) {
  std::vector<std::string> failures = CheckNeedleCamera(ctx, bench);
  const fs::path wedge_bench = ctx.out_dir / "image-to-transducer" / "wedge-sim.json";
  const json steps = ReadJsonFile(bench.string()).at("stage_steps");
  const json wedge = ReadJsonFile(wedge_bench.string()).at("wedge");
  for (const char* part : {"probe", "scanner"})
    if (steps.at(part) != wedge.at(part))
      failures.push_back(bench.string() + ": its " + part + " (" + steps.at(part).dump() + ") is not the one the " +
                         "image-to-transducer stage calibrated (" + wedge_bench.string() + ": " +
                         wedge.at(part).dump() + "): that document does not apply; make the two the same");
  return failures;
}

// The robot-chain bench's marker and imaging against the marker bench's:
// the marker-shape document corrects the shape of the marker as built (the
// design, its twin's manufacturing error) as the tracker sees it in the
// volumes of one probe and imaging (depth, opening, PSF, noise: the
// imaging's own shift of the ridges is in the correction), with one
// tracker's settings, so the two twins, the two imagings and the two
// trackers must be one.
constexpr const char* kMarkerBenchFile = "marker-volume-sim.json";
constexpr const char* kImagingKeys[] = {"probe",          "depth_mm",           "elevation_opening_deg",
                                        "elevation_aperture_mm", "elevation_near_fwhm_mm", "roi_voxels",
                                        "noise",          "min_ridge_height_mm", "surface_radius_mm"};

std::vector<std::string> CheckMarker(const Context& ctx, const fs::path& bench) {
  const fs::path marker_bench = ctx.out_dir / "marker-shape" / kMarkerBenchFile;
  const json chain = ReadJsonFile(bench.string()).at("robot_chain");
  const json marker = ReadJsonFile(marker_bench.string()).at("marker");
  std::vector<std::string> failures;
  const auto differs = [&](const json& a, const json& b, const std::string& what, const char* part = "markers") {
    if (a != b)
      failures.push_back(bench.string() + ": its " + what + " (" + a.dump() + ") is not the one the " +
                         "marker-shape stage calibrated (" + marker_bench.string() + ": " + b.dump() +
                         "): that document does not apply to this bench; make the two benches' " + part + " the same");
  };
  differs(chain.at("shape"), marker.at("shape"), "marker's design");
  differs(chain.at("twin").value("seed", json()), marker.at("twin").value("seed", json()), "marker's twin seed");
  differs(chain.at("twin").value("manufacturing_peak_mm", json()),
          marker.at("twin").value("manufacturing_peak_mm", json()), "marker's manufacturing error");
  const json& ridges = marker.at("ridges");
  if (ridges.value("backend", std::string()) != "volume-twin") {
    failures.push_back(marker_bench.string() + ": its ridges are not measured in volumes (backend \"" +
                       ridges.value("backend", std::string()) + "\"): the robot chain tracks the marker in volumes, " +
                       "so its shape must be calibrated from volumes of the same imaging (backend \"volume-twin\")");
    return failures;
  }
  const json& imaging = chain.at("volume_twin");
  const json& calibrated = ridges.at("volume_twin");
  for (const char* key : kImagingKeys)
    differs(imaging.value(key, json()), calibrated.value(key, json()), std::string("imaging's ") + key,
            "volume_twin imaging and tracker settings");
  return failures;
}

// ---- scoring against the twin's truth ------------------------------------------

RigidTransform PoseOfTruth(const json& six) {
  const std::vector<double> v = six.get<std::vector<double>>();
  return RigidTransform::FromRotationVector(Eigen::Vector3d(v.at(3), v.at(4), v.at(5)),
                                            Eigen::Vector3d(v.at(0), v.at(1), v.at(2)));
}


// Table I against the simulation's known error (the tracker's true
// position errors), T_robot_image against the bench's truth.
void ScoreRobotChain(const CalibrationDocument& evaluation, const json& truth, StageResult* result) {
  const json& r = evaluation.results;
  const bool joint = r.contains("joint");
  const json& table = r.at(joint ? "joint" : "two_step").at("table_I");
  const double rms = table.at("rms_position_error_mm");
  result->lines.push_back(
      "Table I (" + std::string(joint ? "joint AX = ZB" : "two-step") + ", " + std::to_string(table.at("count").get<int>()) +
      " samples): mean position error " + Fixed(table.at("mean_position_error_mm"), 3) + " mm, std x y z " +
      Fixed(table.at("std_position_mm").at(0), 3) + " " + Fixed(table.at("std_position_mm").at(1), 3) + " " +
      Fixed(table.at("std_position_mm").at(2), 3) + " mm, std theta phi psi " + Fixed(table.at("std_theta_rad"), 4) +
      " " + Fixed(table.at("std_phi_rad"), 4) + " " + Fixed(table.at("std_psi_rad"), 4) + " rad; RMS " + Fixed(rms, 3) +
      " mm, max " + Fixed(table.at("max_position_error_mm"), 3) + " mm, 95th pct " +
      Fixed(table.at("p95_position_error_mm"), 3) + " mm");
  // Table I's samples: without the jumps and the joint fit's rejected
  // outliers.
  const json& solution = r.at(joint ? "joint" : "two_step");
  std::vector<int> rejected = solution.at("excluded_jumps").get<std::vector<int>>();
  if (joint) {
    const std::vector<int> outliers = solution.at("rejected_outliers").get<std::vector<int>>();
    rejected.insert(rejected.end(), outliers.begin(), outliers.end());
  }
  // The known error Table I measures: the tracker's true error less its
  // constant parts in the image and the marker frames (absorbed by the fit).
  std::vector<Eigen::Vector3d> errors;
  std::vector<Eigen::Matrix3d> rotations;
  for (const json& s : truth.at("samples")) {
    if (std::find(rejected.begin(), rejected.end(), s.at("sample").get<int>()) != rejected.end()) continue;
    const std::vector<double> e = s.at("tracker_position_error_mm").get<std::vector<double>>();
    errors.emplace_back(e.at(0), e.at(1), e.at(2));
    rotations.push_back(PoseOfTruth(s.at("T_image_marker_true")).rotation());
  }
  const chain::ConstantOffsets offsets = chain::SplitConstantOffsets(errors, rotations);
  double sum = 0, sum_less_constant = 0;
  for (size_t i = 0; i < errors.size(); ++i) {
    sum += errors[i].squaredNorm();
    sum_less_constant += offsets.rest[i].squaredNorm();
  }
  const double n = double(std::max<size_t>(1, errors.size()));
  const double true_rms = std::sqrt(sum / n), true_rms_less_constant = std::sqrt(sum_less_constant / n);
  result->lines.push_back("the twin's true tracker position error over Table I's " + std::to_string(errors.size()) +
                          " samples: RMS " + Fixed(true_rms, 3) + " mm, " + Fixed(true_rms_less_constant, 3) +
                          " mm less its constant parts (image frame " + Fixed(offsets.image.norm(), 3) +
                          " mm, marker frame " + Fixed(offsets.marker.norm(), 3) +
                          " mm: absorbed by the fit); the chain's measured / true " +
                          Fixed(rms / true_rms_less_constant, 2));
  result->numbers["table_I"] = table;
  result->numbers["true_tracker_rms_mm"] = true_rms;
  result->numbers["true_tracker_rms_less_constant_mm"] = true_rms_less_constant;
  result->goals.push_back({"|chain RMS position error / the twin's true tracker RMS less its constant parts - 1| "
                           "(Table I vs the known error)",
                           "x", std::abs(rms / true_rms_less_constant - 1), Goal::Bound::kBelow, 0.2});
  // T_robot_image: the robot frame is the document's first.
  const std::string robot = evaluation.frames.at(0).name;
  for (const NamedTransform& t : evaluation.transforms) {
    if (t.to != robot || t.name.find('@') != std::string::npos) continue;
    const RigidTransform T_true = PoseOfTruth(truth.at("T_robot_image"));
    const TransformError e = CompareTransforms(t.transform, T_true);
    result->numbers["T_robot_image_error_mm"] = e.translation_mm;
    result->numbers["T_robot_image_error_deg"] = e.rotation_rad * 180 / std::numbers::pi;
    std::string line = "T_robot_image vs truth: " + Fixed(e.translation_mm, 3) + " mm, " +
                       Fixed(e.rotation_rad * 180 / std::numbers::pi, 3) + " deg";
    if (t.covariance) {
      const Vector6d xi = t.covariance->side == PerturbationSide::kLeft ? (T_true * t.transform.inverse()).Log()
                                                                        : (t.transform.inverse() * T_true).Log();
      const double d2 = xi.dot(t.covariance->matrix.ldlt().solve(xi));
      // The 3-sigma bound the document states for its covariance (Hotelling's
      // T^2 for a jackknife over few poses), else the chi-square's.
      const json* cov = r.contains(joint ? "joint" : "two_step") && r.at(joint ? "joint" : "two_step").contains("covariance")
                            ? &r.at(joint ? "joint" : "two_step").at("covariance")
                            : nullptr;
      const double bound = cov ? cov->at("three_sigma_squared_mahalanobis").get<double>() : chain::ChiSquareQuantile(6, chain::kThreeSigmaProbability);
      const std::string how = cov ? cov->at("method").get<std::string>() : "the document's covariance";
      line += "; squared Mahalanobis distance " + Fixed(d2, 2) + " (6 dof; 3-sigma bound " + Fixed(bound, 2) +
              (cov ? ", covariance from " + std::to_string(cov->at("independent_poses").get<int>()) + " poses: " + how
                   : std::string()) +
              ")";
      result->numbers["T_robot_image_mahalanobis2"] = d2;
      result->numbers["T_robot_image_mahalanobis2_bound"] = bound;
      result->goals.push_back({"T_robot_image error vs its covariance: squared Mahalanobis distance (3 sigma, 6 dof)",
                               "", d2, Goal::Bound::kBelow, bound});
    }
    result->lines.push_back(line);
  }
}

// The needle protocols' error statistics (ASTM F2554-style) as a line.
std::string Statistics(const json& s) {
  return Fixed(s.at("mean"), 3) + " +- " + Fixed(s.at("std"), 3) + " mm (RMS " + Fixed(s.at("rms"), 3) + ", max " +
         Fixed(s.at("max"), 3) + ", 95th pct " + Fixed(s.at("p95"), 3) + " mm, n = " +
         std::to_string(s.at("count").get<int>()) + ")";
}

// The measured RMS against the twin's known one (20 %: the issue's
// tolerance for a figure against the simulation's error distribution).
void ScoreAgainstTruth(const std::string& figure, double measured, double truth, StageResult* result) {
  result->lines.push_back(figure + ": measured RMS " + Fixed(measured, 3) + " mm, the twin's true " + Fixed(truth, 3) +
                          " mm (measured / true " + Fixed(measured / truth, 2) + ")");
  result->numbers["true_rms_mm"] = truth;
  result->goals.push_back({"|" + figure + " RMS / the twin's true RMS - 1|", "x", std::abs(measured / truth - 1),
                           Goal::Bound::kBelow, 0.2});
}

// The needle paper's water-bath test (0.94 +- 0.46 mm over 26 points).
void ScoreStageSteps(const CalibrationDocument& evaluation, const json& truth, StageResult* result) {
  const json& e = evaluation.results.at("stage_steps").at("error_mm");
  result->lines.push_back("needle / image-plane intersection vs segmented point: " + Statistics(e) +
                          " (the paper: 0.94 +- 0.46 mm)");
  result->lines.push_back("of it, on the twin: the tracker's true error RMS " +
                          Fixed(truth.at("tracker_error_rms_mm"), 3) + " mm, the segmentation's " +
                          Fixed(truth.at("segmentation_error_rms_mm"), 3) + " mm");
  result->numbers["error_mm"] = e;
  ScoreAgainstTruth("intersection error", e.at("rms"), truth.at("error_rms_mm"), result);
}

// The grid test (tip RMS 0.49 mm in the paper): the holes located by the
// checkerboard's pose against the true holes.
void ScoreGrid(const CalibrationDocument& evaluation, const json& truth, StageResult* result) {
  const json& e = evaluation.results.at("grid").at("error_mm");
  result->lines.push_back("tip in each hole vs the hole located by the marker plane: " + Statistics(e) +
                          " (the paper: RMS 0.49 mm)");
  result->numbers["error_mm"] = e;
  ScoreAgainstTruth("tip error", e.at("rms"), truth.at("error_rms_mm"), result);
}

// The pivot test (RMS 0.41 mm in the paper): the least-squares pivot
// against the divot's true position.
void ScorePivot(const CalibrationDocument& evaluation, const json& truth, StageResult* result) {
  const json& p = evaluation.results.at("pivot");
  const std::vector<double> pivot = p.at("pivot_in_tracker_mm").get<std::vector<double>>();
  const std::vector<double> true_pivot = truth.at("pivot").get<std::vector<double>>();
  const double error = std::hypot(pivot.at(0) - true_pivot.at(0), pivot.at(1) - true_pivot.at(1),
                                  pivot.at(2) - true_pivot.at(2));
  const double tip_rms = truth.at("tip_error_rms_mm");
  result->lines.push_back("pivot calibration: RMS " + Fixed(p.at("rms_mm"), 3) + " mm (the paper: 0.41 mm), the " +
                          "paper's axis-to-pivot RMS " + Fixed(p.at("line_rms_mm"), 3) + " mm; the pivot " +
                          Fixed(error, 3) + " mm from the true divot; the tracker's true tip error RMS " +
                          Fixed(tip_rms, 3) + " mm");
  result->numbers["pivot_error_mm"] = error;
  result->numbers["true_tip_rms_mm"] = tip_rms;
  // The pivot is fixed by the needle's swing: a tip error e moves it by
  // about e / tilt along the mean axis (the protocol's noise-off test bounds
  // it by 3 tip RMS / tilt), so that is the goal, not the tip RMS itself.
  const double tilt = p.at("tilt_rms_rad");
  result->lines.push_back("the pivot's conditioning: tilt RMS " + Fixed(tilt * 180 / std::numbers::pi, 1) +
                          " deg, so the tips' error moves it by up to ~" + Fixed(tip_rms / tilt, 3) + " mm");
  result->goals.push_back(
      {"pivot point vs the true divot (3 x tip RMS / tilt)", "mm", error, Goal::Bound::kBelow, 3 * tip_rms / tilt});
}

// ---- the error budget beside the measured error ----------------------------------

void ReportBudget(const json& budget, StageResult* result) {
  if (!budget.value("available", false)) {
    result->failures.push_back("the evaluation has no error budget: " + budget.value("reason", std::string()));
    return;
  }
  const double predicted = budget.at("predicted_rms_mm"), measured = budget.at("measured_rms_mm");
  std::string terms;
  for (const json& t : budget.at("terms"))
    terms += (terms.empty() ? "" : ", ") + t.at("source").get<std::string>() + " " +
             Fixed(t.at("rms_mm").get<double>(), 3);
  result->lines.push_back("error budget (" + budget.at("quantity").get<std::string>() + "): predicted " +
                          Fixed(predicted, 3) + " mm RMS (" + terms + " mm), measured " + Fixed(measured, 3) +
                          " mm: measured / predicted " + Fixed(measured / predicted, 2));
  result->numbers["budget_predicted_rms_mm"] = predicted;
  result->numbers["budget_measured_rms_mm"] = measured;
  result->numbers["budget_terms"] = budget.at("terms");
  // The reported uncertainty covers the error: the measured RMS within 3x
  // the predicted (a run sees one draw of every calibration's error, so the
  // two agree only in expectation; no lower bound for that reason).
  result->goals.push_back({"measured / predicted RMS error (error budget)", "x", measured / predicted,
                           Goal::Bound::kBelow, 3});
}

StageResult RunChainStage(const Context& ctx, const ChainStageSpec& spec) {
  StageResult result;
  const fs::path dir = ctx.out_dir / ("chain-" + spec.protocol);
  fs::create_directories(dir);
  const fs::path bench =
      WriteSeededBench(ctx.fixtures_dir / "benches" / (spec.bench + ".json"), dir / (spec.bench + ".json"), ctx.seed,
                       &result.seeds);
  result.files.push_back(bench);
  std::vector<std::string> args = {"run", "--protocol", spec.protocol, "--bench", bench.string(), "--fixtures",
                                   ctx.fixtures_dir.string(), "--run-dir", (dir / "run").string(), "-o",
                                   (dir / "evaluation.json").string(), "--report-dir", (dir / "report").string(),
                                   "--operator", ctx.operator_name};
  for (const EarlierDocument& d : spec.documents(ctx)) {
    if (!fs::is_regular_file(d.file)) {
      result.failures.push_back(std::string("the ") + d.stage + " stage's document " + d.file.string() +
                                " is not in this session: run that stage first (--only " + d.stage + ",chain-" +
                                spec.protocol + "); the protocol never falls back to the twin's truth");
      continue;
    }
    args.insert(args.end(), {d.option, d.file.string()});
    result.lines.push_back(std::string(d.option + 2) + ": " + d.file.string());
  }
  if (!result.failures.empty()) return result;
  for (const std::string& f : spec.check_bench(ctx, bench)) result.failures.push_back(f);
  if (!result.failures.empty()) return result;
  const ToolRun run = RunTool("eval-chain", args, dir / "eval-chain.log");
  result.files.push_back(run.log);
  if (run.exit_code != 0) {
    result.failures.push_back("eval-chain run failed (exit " + std::to_string(run.exit_code) + "), see " +
                              run.log.string());
    return result;
  }
  result.files.push_back(dir / "evaluation.json");
  result.files.push_back(dir / "report" / "index.html");
  const CalibrationDocument evaluation = ReadDocument(dir / "evaluation.json");
  const json truth = ReadJsonFile((dir / "run" / "truth.json").string());
  spec.score(evaluation, truth, &result);
  ReportBudget(evaluation.results.at("error_budget"), &result);
  return result;
}

std::vector<EarlierDocument> NeedleDocuments(const Context& c) { return {CameraDocument(c), MountDocument(c)}; }

}  // namespace

StageResult RunStageStepsStage(const Context& ctx) {
  return RunChainStage(ctx, {.protocol = "stage-steps",
                             .bench = "stage-steps-sim",
                             .documents = [](const Context& c) {
                               return std::vector{CameraDocument(c), MountDocument(c), ImageDocument(c)};
                             },
                             .check_bench = CheckProbe,
                             .score = ScoreStageSteps});
}

StageResult RunGridStage(const Context& ctx) {
  return RunChainStage(ctx, {.protocol = "grid",
                             .bench = "needle-sim",
                             .documents = NeedleDocuments,
                             .check_bench = CheckNeedleCamera,
                             .score = ScoreGrid});
}

StageResult RunPivotStage(const Context& ctx) {
  return RunChainStage(ctx, {.protocol = "pivot",
                             .bench = "needle-sim",
                             .documents = NeedleDocuments,
                             .check_bench = CheckNeedleCamera,
                             .score = ScorePivot});
}

StageResult RunRobotChainStage(const Context& ctx) {
  return RunChainStage(ctx, {.protocol = "robot-chain",
                             .bench = "robot-chain-sim",
                             .documents = [](const Context& c) { return std::vector{MarkerDocument(c)}; },
                             .check_bench = CheckMarker,
                             .score = ScoreRobotChain});
}

}  // namespace calbench::session
