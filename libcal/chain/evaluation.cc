#include "libcal/chain/evaluation.h"

#include <algorithm>

#include <cmath>
#include <cstdio>

#include "libcal/chain/statistics.h"

namespace calbench::chain {
namespace {

using nlohmann::json;

std::string Fixed(double v, int digits) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

// The errors of the samples Table I is over: without the jumps (as the
// paper) and without the samples the joint fit rejected as outliers
// (gross tracking failures, e.g. a ridge combination one spacing off),
// which the tables count instead; the same samples for both methods.
std::vector<SampleError> TabledErrors(std::vector<SampleError> errors, const std::vector<int>& rejected) {
  std::erase_if(errors, [&](const SampleError& e) {
    return std::find(rejected.begin(), rejected.end(), e.index) != rejected.end();
  });
  return errors;
}

RobotChainEvaluation EvaluateRobot(const ChainLog& log, const EvaluationOptions& options) {
  RobotChainEvaluation r;
  if (log.T_wrist_marker_nominal) r.two_step = SolveTwoStep(log.robot, *log.T_wrist_marker_nominal);
  try {
    r.joint = SolveJoint(log.robot);
  } catch (const ChainInputError& e) {
    // Degenerate for AX = ZB but not for the paper's method: its figures
    // stand, with the reason the joint solve could not run.
    if (!r.two_step) throw ChainInputError(log.source + ": " + e.what());
    r.joint_unavailable = e.what();
  }
  const std::vector<int> rejected = r.joint ? r.joint->rejected_outliers : std::vector<int>{};
  if (r.two_step) {
    r.two_step_errors = TabledErrors(ChainErrors(log.robot, *r.two_step), rejected);
    r.two_step_table = TabulateChainErrors(r.two_step_errors);
  }
  if (r.joint) {
    r.joint_errors = TabledErrors(ChainErrors(log.robot, *r.joint), rejected);
    r.joint_table = TabulateChainErrors(r.joint_errors);
  }
  if (r.joint && options.folds > 0) {
    try {
      r.cross_validation = CrossValidateJoint(log.robot, options.folds);
    } catch (const ChainInputError&) {
      // Too few poses for k folds: the report says no validation was run.
    }
  }
  r.iso9283 = EvaluateIso9283(log.robot, r.preferred());
  return r;
}

ResidualSummary SummaryOf(const std::string& name, const std::string& units, const Summary& s,
                          const std::string& description) {
  ResidualSummary r;
  r.name = name;
  r.units = units;
  r.count = s.count;
  r.rms = s.rms;
  r.mean = s.mean;
  r.max = s.max;
  r.percentiles = {{95, s.p95}};
  r.extra = {{"description", description}, {"std", s.std}, {"percentiles_of", "magnitudes"}};
  return r;
}

json TableJson(const ChainTable& t) {
  return {{"count", t.count},
          {"mean_position_error_mm", t.mean_position_error},
          {"std_position_mm", Vec(t.std_position)},
          {"mean_position_mm", Vec(t.mean_position)},
          {"std_theta_rad", t.std_theta},
          {"std_phi_rad", t.std_phi},
          {"std_psi_rad", t.std_psi},
          {"mean_theta_rad", t.mean_theta},
          {"mean_phi_rad", t.mean_phi},
          {"mean_psi_rad", t.mean_psi},
          {"rms_position_error_mm", t.rms_position_error},
          {"max_position_error_mm", t.max_position_error},
          {"p95_position_error_mm", t.p95_position_error},
          {"rms_angle_error_rad", t.rms_angle_error},
          {"max_angle_error_rad", t.max_angle_error}};
}

json SolutionJson(const ChainSolution& s) {
  json j = {{"method", s.method},
            {"used", s.used.size()},
            {"excluded_jumps", s.excluded_jumps},
            {"rejected_outliers", s.rejected_outliers},
            {"residual_sigma_omega_rad", Vec(s.residual_sigma.head<3>())},
            {"residual_sigma_t_mm", Vec(s.residual_sigma.tail<3>())}};
  if (!s.covariance_method.empty()) {
    j["covariance"] = {{"method", s.covariance_method == "jackknife"
                                      ? "delete-one-pose jackknife over the fit's poses (a repeated visit's cycles are one pose)"
                                      : "Gauss-Newton at the optimum, residuals whitened by the per-component sigma (too few poses for the jackknife: fewer than " +
                                            std::to_string(kMinJackknifePoses) + ")"},
                       {"independent_poses", s.covariance_units},
                       {"three_sigma_squared_mahalanobis", ThreeSigmaSquaredMahalanobis(s)},
                       {"three_sigma_note",
                        "an error of T_robot_image or T_wrist_marker (6-vector twist) lies within this squared "
                        "Mahalanobis distance of its covariance with 99.73 % probability: chi-square (6 dof) for "
                        "the Gauss-Newton covariance, Hotelling's T^2 for the jackknife's (independent_poses - 1 dof)"}};
  }
  return j;
}

json SummaryJson(const Summary& s) {
  return {{"count", s.count}, {"mean", s.mean}, {"std", s.std}, {"rms", s.rms}, {"max", s.max}, {"p95", s.p95}};
}

void AddTransform(CalibrationDocument& doc, const std::string& to, const std::string& from,
                  const std::string& qualifier, const RigidTransform& T,
                  const std::optional<TransformCovariance>& cov) {
  NamedTransform n;
  n.name = "T_" + to + "_" + from + (qualifier.empty() ? "" : "@" + qualifier);
  n.to = to;
  n.from = from;
  n.transform = T;
  n.covariance = cov;
  doc.transforms.push_back(n);
}

const char* kOutlierHandling =
    "samples the tracker's innovation filter flagged as jumps are excluded (as in the paper); the joint "
    "solve fits with a Huber loss on the whitened chain error, then rejects samples whose squared whitened "
    "error exceeds the chi-square (6 dof) 99.9 % quantile and refits on the rest; both lists are reported "
    "by sample number, and Table I (both methods) is over the samples without either, their counts beside it";

void RobotDocument(const ChainLog& log, const RobotChainEvaluation& r, CalibrationDocument& doc) {
  const std::string R = log.frame("robot"), W = log.frame("wrist"), im = log.frame("image"), M = log.frame("marker");
  doc.frames = {{R, "the robot's base frame (encoders, nominal kinematics)"},
                {W, "the robot's wrist (flange) frame"},
                {im, "the ultrasound image (volume) frame the tracker reports in"},
                {M, "the marker's body frame: z along the instrument shaft (theta is the roll about it)"}};
  json results = {{"protocol", "robot-chain"},
                  {"method", "marker paper eqs. 39-41: E = T_M^R T_im^R T_A^im T_M^A"},
                  {"samples", log.robot.size()},
                  {"outlier_handling", kOutlierHandling},
                  {"error_definitions",
                   {{"position", "tracked minus robot marker origin, image frame (mm)"},
                    {"theta_phi_psi", "rotation vector of E about the marker's z (theta), x (phi), y (psi) (rad)"}}}};
  if (r.two_step) {
    AddTransform(doc, R, im, "two_step", r.two_step->T_robot_image, std::nullopt);
    AddTransform(doc, W, M, "two_step", r.two_step->T_wrist_marker, std::nullopt);
    results["two_step"] = SolutionJson(*r.two_step);
    results["two_step"]["table_I"] = TableJson(r.two_step_table);
  }
  if (r.joint) {
    AddTransform(doc, R, im, "", r.joint->T_robot_image, r.joint->cov_robot_image);
    AddTransform(doc, W, M, "", r.joint->T_wrist_marker, r.joint->cov_wrist_marker);
    results["joint"] = SolutionJson(*r.joint);
    results["joint"]["table_I"] = TableJson(r.joint_table);
  } else {
    results["joint_unavailable"] = r.joint_unavailable;
  }
  if (r.cross_validation) {
    json folds = json::array();
    for (const FoldResult& f : r.cross_validation->results)
      folds.push_back({{"fold", f.fold}, {"train", f.train}, {"test", f.test},
                       {"rms_position_error_mm", f.rms_position_error}, {"rms_angle_error_rad", f.rms_angle_error}});
    results["cross_validation"] = {{"folds", r.cross_validation->folds},
                                   {"assignment", "sample i to fold i mod k"},
                                   {"rms_position_error_mm", r.cross_validation->rms_position_error},
                                   {"rms_angle_error_rad", r.cross_validation->rms_angle_error},
                                   {"per_fold", folds}};
  }
  json iso = json::array();
  for (const PoseFigures& p : r.iso9283)
    iso.push_back({{"pose", p.visit}, {"cycles", p.cycles}, {"AP_p_mm", p.AP_p}, {"AP_xyz_mm", Vec(p.AP_xyz)},
                   {"AP_abc_rad", Vec(p.AP_abc)}, {"RP_l_mm", p.RP_l}, {"RP_abc_rad", Vec(p.RP_abc)}});
  results["iso9283"] = {{"standard", "ISO 9283:1998 7.2.1 (AP), 7.2.2 (RP)"},
                        {"measured_by", "the tracker through the chain solution (its noise is included)"},
                        {"cycles_asked", kIso9283Cycles},
                        {"poses", iso}};
  std::vector<double> norms, angles;
  for (const SampleError& e : r.preferred_errors())
    norms.push_back(e.position.norm()), angles.push_back(Eigen::Vector3d(e.theta, e.phi, e.psi).norm());
  doc.residuals.push_back(SummaryOf("chain_position_error", "mm", Summarize(norms),
                                    "|position of E|, " + r.preferred().method + ", jumps and rejected outliers excluded"));
  doc.residuals.push_back(SummaryOf("chain_angle_error", "rad", Summarize(angles),
                                    "|rotation of E|, " + r.preferred().method + ", jumps and rejected outliers excluded"));
  doc.results.update(results);
}

const char* kBudgetMethod =
    "first-order propagation of each source's covariance to every sample's error (central-difference "
    "Jacobians), sources independent; predicted RMS = sqrt(sum of the terms' squares)";
const char* kBudgetCommonNote =
    "calibration terms are one draw per run (a bias common to every sample): a single run's measured RMS "
    "scatters about the predicted one; over many calibrations they agree in expectation";

double VarianceShare(const BudgetTerm& t, const ErrorBudget& b) {
  const double total = b.predicted_rms_mm * b.predicted_rms_mm;
  return total > 0 ? t.rms_mm * t.rms_mm / total : 0;
}

FigureTable BudgetTable(const ErrorBudget& b) {
  FigureTable t{"Error budget: " + b.quantity + " (predicted from every source's covariance, beside the measured)",
                {"source", "kind", "RMS (mm)", "share of predicted variance (%)"},
                {}};
  for (const BudgetTerm& term : b.terms)
    t.rows.push_back({term.source, term.common ? "calibration (common)" : "noise (per sample)", Fixed(term.rms_mm, 3),
                      Fixed(100 * VarianceShare(term, b), 1)});
  t.rows.push_back({"predicted (all sources)", "", Fixed(b.predicted_rms_mm, 3), "100.0"});
  t.rows.push_back({"measured (this run)", "", Fixed(b.measured_rms_mm, 3),
                    b.predicted_rms_mm > 0 ? "measured / predicted " + Fixed(b.measured_rms_mm / b.predicted_rms_mm, 2)
                                           : ""});
  return t;
}

}  // namespace

const char* const kNoBudgetReason =
    "no error budget: a recorded log carries no calibration covariances (a live run, eval-chain run, "
    "predicts one; evaluate --budget takes a run's from its evaluation document)";

nlohmann::json ErrorBudgetJson(const ErrorBudget& b) {
  json terms = json::array();
  for (const BudgetTerm& t : b.terms)
    terms.push_back({{"source", t.source}, {"common", t.common}, {"rms_mm", t.rms_mm},
                     {"variance_share", VarianceShare(t, b)}});
  return {{"available", true},
          {"quantity", b.quantity},
          {"method", kBudgetMethod},
          {"note", kBudgetCommonNote},
          {"terms", terms},
          {"predicted_rms_mm", b.predicted_rms_mm},
          {"measured_rms_mm", b.measured_rms_mm},
          {"measured_over_predicted", b.predicted_rms_mm > 0 ? json(b.measured_rms_mm / b.predicted_rms_mm) : json()}};
}

ErrorBudget ErrorBudgetFromJson(const nlohmann::json& j, const std::string& source) {
  const auto refuse = [&](const std::string& why) -> ErrorBudget {
    throw ChainInputError(source + ": " + why + "; give the evaluation document of a live run (eval-chain run)");
  };
  if (!j.is_object() || !j.value("available", false))
    return refuse("results.error_budget: the document holds no error budget");
  try {
    std::vector<BudgetTerm> terms;
    for (const json& t : j.at("terms"))
      terms.push_back({t.at("source").get<std::string>(), t.at("common").get<bool>(), t.at("rms_mm").get<double>()});
    ErrorBudget b = MakeErrorBudget(j.at("quantity").get<std::string>(), std::move(terms),
                                    j.at("measured_rms_mm").get<double>());
    b.predicted_rms_mm = j.at("predicted_rms_mm").get<double>();  // as recorded, not recomputed
    return b;
  } catch (const json::exception& e) {
    return refuse("results.error_budget: " + std::string(e.what()));
  }
}

ChainEvaluation EvaluateChainLog(const ChainLog& log, const EvaluationOptions& options) {
  ChainEvaluation e;
  e.protocol = log.protocol;
  e.budget = options.budget;
  try {
    switch (log.protocol) {
      case ChainProtocol::kRobotChain:
        e.robot = EvaluateRobot(log, options);
        break;
      case ChainProtocol::kPivot: {
        std::vector<RigidTransform> poses;
        for (const PivotSample& s : log.pivot) poses.push_back(s.T_tracker_needle);
        e.pivot = EvaluatePivot(poses);
        break;
      }
      case ChainProtocol::kStageSteps:
        e.stage = EvaluateStageSteps(log.stage);
        break;
      case ChainProtocol::kGrid:
        e.grid = EvaluateGrid(log.T_camera_plate, log.layout, log.grid);
        break;
    }
  } catch (const ChainInputError& error) {
    const std::string m = error.what();
    if (m.starts_with(log.source + ": ")) throw;
    throw ChainInputError(log.source + ": " + m);
  }
  return e;
}

std::vector<FigureTable> EvaluationTables(const ChainLog& log, const ChainEvaluation& e) {
  std::vector<FigureTable> tables;
  if (e.robot) {
    FigureTable t{"TABLE I: marker tracking accuracy (" + std::to_string(log.robot.size()) + " samples, " + log.source + ")",
                  {"method", "mean position error (mm)", "std x (mm)", "std y (mm)", "std z (mm)", "std theta (rad)",
                   "std phi (rad)", "std psi (rad)"},
                  {}};
    FigureTable astm{"ASTM F2554-style position error statistics",
                     {"method", "n", "mean (mm)", "RMS (mm)", "max (mm)", "95th pct (mm)", "RMS angle (rad)", "excluded jumps",
                      "rejected outliers"},
                     {}};
    const auto add = [&](const ChainSolution& s, const ChainTable& c) {
      t.rows.push_back({s.method, Fixed(c.mean_position_error, 2), Fixed(c.std_position.x(), 2),
                        Fixed(c.std_position.y(), 2), Fixed(c.std_position.z(), 2), Fixed(c.std_theta, 3),
                        Fixed(c.std_phi, 3), Fixed(c.std_psi, 3)});
      astm.rows.push_back({s.method, std::to_string(c.count), Fixed(c.mean_position_error, 2),
                           Fixed(c.rms_position_error, 2), Fixed(c.max_position_error, 2),
                           Fixed(c.p95_position_error, 2), Fixed(c.rms_angle_error, 3),
                           std::to_string(s.excluded_jumps.size()), std::to_string(s.rejected_outliers.size())});
    };
    if (e.robot->two_step) add(*e.robot->two_step, e.robot->two_step_table);
    if (e.robot->joint) add(*e.robot->joint, e.robot->joint_table);
    tables.push_back(t);
    tables.push_back(astm);
    if (e.robot->cross_validation) {
      FigureTable cv{std::to_string(e.robot->cross_validation->folds) + "-fold held-out validation (joint AX=ZB)",
                     {"fold", "fit on", "held out", "RMS position (mm)", "RMS angle (rad)"}, {}};
      for (const FoldResult& f : e.robot->cross_validation->results)
        cv.rows.push_back({std::to_string(f.fold), std::to_string(f.train), std::to_string(f.test),
                           Fixed(f.rms_position_error, 3), Fixed(f.rms_angle_error, 4)});
      cv.rows.push_back({"all", "", "", Fixed(e.robot->cross_validation->rms_position_error, 3),
                         Fixed(e.robot->cross_validation->rms_angle_error, 4)});
      tables.push_back(cv);
    }
    if (!e.robot->iso9283.empty()) {
      FigureTable iso{"ISO 9283 pose accuracy AP and repeatability RP (" + e.robot->preferred().method + ")",
                      {"pose", "cycles", "AP_p (mm)", "AP_a (rad)", "AP_b (rad)", "AP_c (rad)", "RP_l (mm)",
                       "RP_a (rad)", "RP_b (rad)", "RP_c (rad)"},
                      {}};
      for (const PoseFigures& p : e.robot->iso9283)
        iso.rows.push_back({std::to_string(p.visit), std::to_string(p.cycles), Fixed(p.AP_p, 3),
                            Fixed(p.AP_abc.x(), 4), Fixed(p.AP_abc.y(), 4), Fixed(p.AP_abc.z(), 4), Fixed(p.RP_l, 3),
                            Fixed(p.RP_abc.x(), 4), Fixed(p.RP_abc.y(), 4), Fixed(p.RP_abc.z(), 4)});
      tables.push_back(iso);
    }
  }
  if (e.pivot) {
    tables.push_back({"Pivot test (" + std::to_string(log.pivot.size()) + " poses, tilt RMS " +
                          Fixed(e.pivot->tilt_rms_rad * 180 / M_PI, 1) + " deg)",
                      {"estimate", "pivot x (mm)", "pivot y (mm)", "pivot z (mm)", "RMS error (mm)"},
                      {{"nearest point to the needle axes (paper)", Fixed(e.pivot->line_pivot.x(), 2),
                        Fixed(e.pivot->line_pivot.y(), 2), Fixed(e.pivot->line_pivot.z(), 2), Fixed(e.pivot->line_rms, 2)},
                       {"pivot calibration (tip " + Fixed(e.pivot->tip_in_tool.x(), 2) + ", " +
                            Fixed(e.pivot->tip_in_tool.y(), 2) + ", " + Fixed(e.pivot->tip_in_tool.z(), 2) +
                            " mm in the needle frame)",
                        Fixed(e.pivot->pivot_in_tracker.x(), 2), Fixed(e.pivot->pivot_in_tracker.y(), 2),
                        Fixed(e.pivot->pivot_in_tracker.z(), 2), Fixed(e.pivot->rms, 2)}}});
  }
  const auto astm_row = [](const std::string& what, const Summary& s) {
    return std::vector<std::string>{what, std::to_string(s.count), Fixed(s.mean, 2) + " +- " + Fixed(s.std, 2),
                                    Fixed(s.rms, 2), Fixed(s.max, 2), Fixed(s.p95, 2)};
  };
  const std::vector<std::string> astm_header = {"error", "n", "mean +- std (mm)", "RMS (mm)", "max (mm)", "95th pct (mm)"};
  if (e.stage)
    tables.push_back({"Stage-steps test: estimated needle/image-plane intersection vs segmented point", astm_header,
                      {astm_row("distance", e.stage->error)}});
  if (e.grid)
    tables.push_back({"Grid test: tip in each hole vs the hole located by the marker plane (" +
                          std::to_string(log.layout.rows) + " x " + std::to_string(log.layout.cols) + " holes at " +
                          Fixed(log.layout.pitch_mm, 1) + " mm)",
                      astm_header, {astm_row("tip error", e.grid->error)}});
  if (e.budget) tables.push_back(BudgetTable(*e.budget));
  return tables;
}

CalibrationDocument MakeChainEvaluationDocument(const ChainLog& log, const ChainEvaluation& e, Provenance provenance) {
  CalibrationDocument doc;
  doc.kind = DocumentKind::kChainEvaluation;
  doc.results = {{"protocol", ToString(log.protocol)},
                 {"source", log.source},
                 {"reporting", "ASTM F2554-style: mean, std, RMS, max, 95th percentile, with the test conditions"},
                 {"test_conditions", log.conditions},
                 {"samples", log.size()}};
  if (e.robot) RobotDocument(log, *e.robot, doc);
  if (e.pivot) {
    doc.frames = {{log.frame("tracker"), "the needle tracker's frame (camera)"},
                  {log.frame("needle"), "the needle's frame: z along its axis"}};
    doc.results["pivot"] = {{"tip_in_needle_mm", Vec(e.pivot->tip_in_tool)},
                            {"pivot_in_tracker_mm", Vec(e.pivot->pivot_in_tracker)},
                            {"rms_mm", e.pivot->rms},
                            {"line_pivot_mm", Vec(e.pivot->line_pivot)},
                            {"line_rms_mm", e.pivot->line_rms},
                            {"tilt_rms_rad", e.pivot->tilt_rms_rad}};
    doc.residuals.push_back(SummaryOf("pivot_axis_distance", "mm", Summarize(e.pivot->line_residuals),
                                      "distance of each estimated needle axis to the pivot (the needle paper's)"));
    doc.residuals.push_back(SummaryOf("pivot_tip_residual", "mm", Summarize(e.pivot->residuals),
                                      "|R_i tip + t_i - pivot| of the pivot calibration"));
  }
  if (e.stage) {
    doc.frames = {{log.frame("image"), "the ultrasound image frame: x lateral, y depth, z out of the image plane"}};
    json points = json::array();
    for (size_t i = 0; i < log.stage.size(); ++i)
      points.push_back({{"sample", log.stage[i].index}, {"stage_mm", log.stage[i].stage_mm},
                        {"estimated_mm", {e.stage->estimated[i].x(), e.stage->estimated[i].y()}},
                        {"segmented_mm", {log.stage[i].segmented.x(), log.stage[i].segmented.y()}},
                        {"error_mm", e.stage->errors[i]}});
    doc.results["stage_steps"] = {{"error_mm", SummaryJson(e.stage->error)}, {"points", points}};
    doc.residuals.push_back(SummaryOf("intersection_error", "mm", e.stage->error,
                                      "estimated needle/image-plane intersection to the segmented point"));
  }
  if (e.grid) {
    doc.frames = {{log.frame("camera"), "the needle tracker's camera frame"},
                  {log.frame("plate"), "the marker plane's (checkerboard) frame; holes in its x-y plane"}};
    AddTransform(doc, log.frame("camera"), log.frame("plate"), "", log.T_camera_plate, std::nullopt);
    json holes = json::array();
    for (size_t i = 0; i < log.grid.size(); ++i)
      holes.push_back({{"sample", log.grid[i].index}, {"row", log.grid[i].row}, {"col", log.grid[i].col},
                       {"hole_mm", Vec(e.grid->holes[i])}, {"error_mm", Vec(e.grid->errors[i])}});
    doc.results["grid"] = {{"rows", log.layout.rows}, {"cols", log.layout.cols}, {"pitch_mm", log.layout.pitch_mm},
                           {"error_mm", SummaryJson(e.grid->error)}, {"holes", holes}};
    doc.residuals.push_back(SummaryOf("tip_error", "mm", e.grid->error, "|estimated tip - hole|, camera frame"));
  }
  doc.results["error_budget"] =
      e.budget ? ErrorBudgetJson(*e.budget) : json{{"available", false}, {"reason", kNoBudgetReason}};
  doc.provenance = std::move(provenance);
  return doc;
}

}  // namespace calbench::chain
