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
#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>

#include <Eigen/Cholesky>

#include "apps/calbench-session/seeds.h"
#include "apps/calbench-session/session.h"
#include "apps/calbench-session/tools.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"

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
  std::vector<std::string> settings;  // eval-chain run --set (the session's protocol parameters)
};

// ---- is a document valid for the chain bench ----------------------------------

// The robot-chain bench's marker against the marker bench's: the
// marker-shape document corrects the shape of the marker as built (the
// design, its twin's manufacturing error), so the two twins must be one.
std::vector<std::string> CheckMarker(const Context& ctx, const fs::path& bench) {
  const fs::path marker_bench = ctx.out_dir / "marker-shape" / "marker-sim.json";
  const json chain = ReadJsonFile(bench.string()).at("robot_chain");
  const json marker = ReadJsonFile(marker_bench.string()).at("marker");
  std::vector<std::string> failures;
  const auto differs = [&](const json& a, const json& b, const std::string& what) {
    if (a != b)
      failures.push_back(bench.string() + ": its marker's " + what + " (" + a.dump() + ") is not the one the " +
                         "marker-shape stage calibrated (" + marker_bench.string() + ": " + b.dump() +
                         "): that document does not apply to this marker; make the two benches' markers the same");
  };
  differs(chain.at("shape"), marker.at("shape"), "design");
  differs(chain.at("twin").value("seed", json()), marker.at("twin").value("seed", json()), "twin seed");
  differs(chain.at("twin").value("manufacturing_peak_mm", json()),
          marker.at("twin").value("manufacturing_peak_mm", json()), "manufacturing error");
  return failures;
}

// ---- scoring against the twin's truth ------------------------------------------

RigidTransform PoseOfTruth(const json& six) {
  const std::vector<double> v = six.get<std::vector<double>>();
  return RigidTransform::FromRotationVector(Eigen::Vector3d(v.at(3), v.at(4), v.at(5)),
                                            Eigen::Vector3d(v.at(0), v.at(1), v.at(2)));
}

// chi-square (6 dof) 99.73 % quantile: "within 3 sigma" for a 6-dof error.
constexpr double kChi2Six3Sigma = 20.06;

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
  double sum = 0;
  for (const json& s : truth.at("samples")) {
    const std::vector<double> e = s.at("tracker_position_error_mm").get<std::vector<double>>();
    sum += e.at(0) * e.at(0) + e.at(1) * e.at(1) + e.at(2) * e.at(2);
  }
  const double true_rms = std::sqrt(sum / double(std::max<size_t>(1, truth.at("samples").size())));
  result->lines.push_back("the twin's true tracker position error: RMS " + Fixed(true_rms, 3) +
                          " mm; the chain's measured / true " + Fixed(rms / true_rms, 2));
  result->numbers["table_I"] = table;
  result->numbers["true_tracker_rms_mm"] = true_rms;
  result->goals.push_back({"|chain RMS position error / the twin's true tracker RMS - 1| (Table I vs the known error)",
                           "x", std::abs(rms / true_rms - 1), Goal::Bound::kBelow, 0.2});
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
      line += "; squared Mahalanobis distance " + Fixed(d2, 2) + " (6 dof)";
      result->numbers["T_robot_image_mahalanobis2"] = d2;
      result->goals.push_back({"T_robot_image error vs its covariance: squared Mahalanobis distance (3 sigma, 6 dof)",
                               "", d2, Goal::Bound::kBelow, kChi2Six3Sigma});
    }
    result->lines.push_back(line);
  }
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
  for (const std::string& s : spec.settings) args.insert(args.end(), {"--set", s});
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

}  // namespace

StageResult RunRobotChainStage(const Context& ctx) {
  return RunChainStage(ctx, {.protocol = "robot-chain",
                             .bench = "robot-chain-sim",
                             .documents = [](const Context& c) { return std::vector{MarkerDocument(c)}; },
                             .check_bench = CheckMarker,
                             .score = ScoreRobotChain,
                             .settings = {}});
}

}  // namespace calbench::session
