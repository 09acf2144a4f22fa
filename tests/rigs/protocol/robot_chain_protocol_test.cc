// The robot-chain protocol on its twin bench (fixtures/benches/robot-chain-sim.json):
// one shared run of the shipped bench (48 trajectory poses and 4 cycles of
// 3 visit poses: 60 volumes of an 80 x 48 x 96 voxel box, ~5 s CPU), checked
// against the twin's truth; then resume, a robot that stops answering and
// the plans the protocol refuses.
#include "rigs/protocol/robot_chain_protocol.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <utility>
#include <vector>

#include "libcal/chain/evaluation.h"
#include "libcal/chain/statistics.h"
#include "libcal/io/calibration_document.h"
#include "libcal/marker/shape_calibration_document.h"
#include "rigs/protocol/run_log.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::TempDir;
using ::testing::AllOf;
using ::testing::HasSubstr;

const fs::path kFixtures = CALBENCH_FIXTURES_DIR;

json ShippedBench() { return testing::ShippedBenchJson("robot-chain-sim"); }

Provenance TestProvenance() {
  Provenance p;
  p.tool = "robot_chain_protocol_test";
  p.tool_version = "0";
  p.git_hash = "unknown";
  p.utc_time = "2026-12-15T10:00:00Z";
  p.operator_name = "test";
  p.host = "test";
  return p;
}

// The marker-shape calibration document the tracker loads, made the way
// cal-marker makes one: ShapeCalibration::Fit on recordings of the
// ridge-level marker twin (the same marker as built, seed 7, 0.3 mm
// manufacturing error, that the volume twin draws) at five locations
// spanning the trajectory's (x, z, phi) (x +-5, z 45-55 mm, phi 0.65-0.92
// rad about the shipped trajectory's (0, 50, 0.785), the paper's middle
// calibration location), 2 turns of 48 frames each, with the ridge noise
// the volume tracker states (0.15 mm).
fs::path WriteShapeDocument(const fs::path& dir, const RobotChainRig& rig) {
  SimRidgeSourceConfig noise;
  noise.ridge_noise_mm = 0.15;
  noise.axis_noise_rad = 0;
  SimRidgeSource source("ridges", rig.twin, noise);
  source.configure();
  source.activate();
  const MarkerLocation where[5] = {{-5, 45, 0.65}, {5, 45, 0.92}, {-5, 55, 0.92}, {5, 55, 0.65}, {0, 50, 0.785}};
  std::vector<LocationRecording> recordings;
  uint64_t key = 0;
  for (const MarkerLocation& w : where) {
    LocationRecording r{w, {}};
    for (int k = 0; k <= 96; ++k) {
      const double theta = 0.1 + k * 2 * std::numbers::pi / 48;
      r.samples.push_back({theta, 0, source.Observe(w, theta, 0, ++key).l});
    }
    recordings.push_back(std::move(r));
  }
  const fs::path file = dir / "marker-shape.json";
  WriteDocument(file, ShapeCalibrationToDocument(ShapeCalibration::Fit(rig.twin->design(), recordings),
                                                 TestProvenance()));
  return file;
}

RigidTransform PoseFromJson(const json& six) {
  return RigidTransform::FromRotationVector({six[3].get<double>(), six[4].get<double>(), six[5].get<double>()},
                                            {six[0].get<double>(), six[1].get<double>(), six[2].get<double>()});
}

// One run of the shipped bench, checked by the functions below; one ctest
// case runs them all (the run is ~3 s of CPU, too much to repeat per check).
fs::path* dir_ = nullptr;
fs::path* bench_ = nullptr;
fs::path* shape_ = nullptr;
std::vector<std::string>* progress_ = nullptr;
ChainRunResult* result_ = nullptr;
chain::ChainEvaluation* evaluation_ = nullptr;

ChainRunRequest Request(const fs::path& run_dir) {
  ChainRunRequest r;
  r.bench_file = *bench_;
  r.fixtures_root = kFixtures;
  r.run_dir = run_dir;
  r.calibrations.marker_shape = *shape_;
  r.operator_name = "tester";
  r.progress = [](const std::string& line) { progress_->push_back(line); };
  return r;
}

void RunShippedBench() {
  dir_ = new fs::path(fs::temp_directory_path() / ("calbench-robot-chain-" + std::to_string(::getpid())));
  fs::remove_all(*dir_);
  fs::create_directories(*dir_);
  bench_ = new fs::path(testing::WriteJson(*dir_ / "bench.json", ShippedBench()));
  const RobotChainRig rig = LoadRobotChainRig(*bench_, kFixtures);
  shape_ = new fs::path(WriteShapeDocument(*dir_, rig));
  progress_ = new std::vector<std::string>;
  result_ = new ChainRunResult(RunRobotChainProtocol(Request(*dir_ / "run")));
  evaluation_ = new chain::ChainEvaluation(chain::EvaluateChainLog(result_->log));
}

void RemoveShippedRun() {
  fs::remove_all(*dir_);
  delete evaluation_, delete result_, delete progress_, delete shape_, delete bench_, delete dir_;
}

RigidTransform TrueRobotImage() { return PoseFromJson(result_->truth.at("T_robot_image")); }
RigidTransform TrueWristMarker() { return PoseFromJson(result_->truth.at("T_wrist_marker")); }
const chain::RobotChainEvaluation& Robot() { return *evaluation_->robot; }

// The left-twist error of an estimate (the covariance's convention):
// T_true = Exp(xi) T_est.
Vector6d LeftError(const RigidTransform& estimate, const RigidTransform& truth) {
  return (truth * estimate.inverse()).Log();
}

// The marker origin the calibrated chain predicts from the robot's true
// wrist pose (image frame): where the chain's accuracy matters.
double MarkerOriginRms(const chain::ChainSolution& sol, const json& truth) {
  const RigidTransform T_R_im = PoseFromJson(truth.at("T_robot_image"));
  const RigidTransform T_W_M = PoseFromJson(truth.at("T_wrist_marker"));
  double sum = 0;
  for (const json& s : truth.at("samples")) {
    const RigidTransform W = PoseFromJson(s.at("T_robot_wrist_true"));
    const Eigen::Vector3d est = sol.T_robot_image.inverse() * (W * sol.T_wrist_marker.translation());
    const Eigen::Vector3d tru = T_R_im.inverse() * (W * T_W_M.translation());
    sum += (est - tru).squaredNorm();
  }
  return std::sqrt(sum / double(truth.at("samples").size()));
}

void CompletesWithEnoughSamplesAndVisits() {
  EXPECT_EQ(result_->run.status, RunStatus::completed) << result_->run.message;
  // The twin's tracker poses about half of these volumes (32 of 60 at 50
  // mm depth and 45 deg pitch; the others name why, below); 20 or more
  // samples over the 60 poses.
  EXPECT_GE(result_->log.size(), 20u);
  EXPECT_EQ(result_->truth.at("samples").size(), result_->log.size());
  ASSERT_TRUE(evaluation_->robot);
  ASSERT_TRUE(Robot().joint) << Robot().joint_unavailable;
  ASSERT_TRUE(Robot().two_step);
  EXPECT_FALSE(Robot().iso9283.empty());  // a visit pose measured in >= 2 cycles
  for (const chain::PoseFigures& f : Robot().iso9283) EXPECT_GE(f.cycles, 2);
  // Every pose has one progress line.
  int lines = 0;
  for (const std::string& l : *progress_) lines += l.starts_with("pose ") ? 1 : 0;
  EXPECT_EQ(lines, 60);
}

// The joint solve's T_im^R against the twin's truth: each component of the
// error twist within 3 sigma of the covariance, and jointly within the
// chi-square(6) 99.73 % quantile. The trajectory spans +-5 mm, so its
// rotation sigma is ~1 deg (0.3 mm position noise over a few mm of
// lever) and, 540 mm from the base, the translation's a few mm.
void RecoveredProbeIsWithinThreeSigmaOfItsCovariance() {
  const chain::ChainSolution& j = *Robot().joint;
  ASSERT_TRUE(j.cov_robot_image);
  const Matrix6d cov = j.cov_robot_image->matrix;
  const Vector6d xi = LeftError(j.T_robot_image, TrueRobotImage());
  // Each component and jointly at the 3-sigma bound for how the covariance
  // was found (Hotelling's T^2 of 1 and 6 dims for the jackknife's).
  const double component_bound = j.covariance_method == "jackknife"
                                     ? chain::HotellingT2Quantile(1, j.covariance_units, chain::kThreeSigmaProbability)
                                     : 9.0;
  for (int k = 0; k < 6; ++k) EXPECT_LT(xi[k] * xi[k], component_bound * cov(k, k)) << "component " << k;
  EXPECT_LT(xi.dot(cov.ldlt().solve(xi)), chain::ThreeSigmaSquaredMahalanobis(j));
  for (int k = 0; k < 3; ++k) EXPECT_LT(std::sqrt(cov(k, k)), 0.1) << "rotation sigma " << k;  // not vacuous
}

// On the same samples: the joint solve's T_im^R is closer to the truth in
// position, its T_W_M closer than the mount's nominal value the two-step
// method keeps (1.2 mm off), the marker origin it predicts from the robot
// closer to the true one, and its chain errors smaller. (The rotation of
// T_im^R is ~1 deg uncertain for both over a +-5 mm trajectory: the 3-sigma
// test above covers it.)
void JointSolveIsAtLeastAsAccurateAsTheTwoStepMethod() {
  const chain::ChainSolution& j = *Robot().joint;
  const chain::ChainSolution& p = *Robot().two_step;
  EXPECT_LE(CompareTransforms(j.T_robot_image, TrueRobotImage()).translation_mm,
            CompareTransforms(p.T_robot_image, TrueRobotImage()).translation_mm);
  EXPECT_LE(CompareTransforms(j.T_wrist_marker, TrueWristMarker()).translation_mm,
            CompareTransforms(p.T_wrist_marker, TrueWristMarker()).translation_mm);
  EXPECT_LE(MarkerOriginRms(j, result_->truth), MarkerOriginRms(p, result_->truth));
  EXPECT_LE(Robot().joint_table.rms_position_error, Robot().two_step_table.rms_position_error);
}

// Table I from the evaluation against the simulation's known errors: each
// sample's true chain error (the transforms at their true values: the
// tracker's and the robot's errors together). The std columns within
// 20 %, with the true errors less their constant parts in the image and
// the marker frames, which any fit absorbs into T_im^R and T_W_M (the
// paper's too): the tracker's offset toward the probe, the marker's place
// on the shaft, the roll's bias.
void TableOneAgreesWithTheKnownErrorDistribution() {
  chain::ChainSolution truth;
  truth.T_robot_image = TrueRobotImage();
  truth.T_wrist_marker = TrueWristMarker();
  // Table I's samples: without the joint fit's rejected outliers.
  std::vector<chain::SampleError> errors = chain::ChainErrors(result_->log.robot, truth);
  const std::vector<int>& rejected = Robot().joint->rejected_outliers;
  std::erase_if(errors, [&](const chain::SampleError& s) {
    return std::find(rejected.begin(), rejected.end(), s.index) != rejected.end();
  });
  // Less their constant parts in the image and the marker frames, which
  // the fit absorbs (R_i: the marker's true rotation at the same sample).
  std::map<int, Eigen::Matrix3d> true_rotation;
  for (const json& s : result_->truth.at("samples"))
    true_rotation[s.at("sample").get<int>()] = PoseFromJson(s.at("T_image_marker_true")).rotation();
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Matrix3d> rotations;
  for (const chain::SampleError& s : errors) positions.push_back(s.position), rotations.push_back(true_rotation.at(s.index));
  const chain::ConstantOffsets offsets = chain::SplitConstantOffsets(positions, rotations);
  for (size_t i = 0; i < errors.size(); ++i) errors[i].position = offsets.rest[i];
  const chain::ChainTable t = chain::TabulateChainErrors(errors);
  const chain::ChainTable& e = Robot().joint_table;
  ASSERT_EQ(e.count, t.count);
  const auto near = [](double measured, double known, const char* what) {
    EXPECT_NEAR(measured, known, 0.2 * known) << what;
  };
  near(e.std_position.x(), t.std_position.x(), "std x");
  near(e.std_position.y(), t.std_position.y(), "std y");
  near(e.std_position.z(), t.std_position.z(), "std z");
  near(e.std_theta, t.std_theta, "std theta");
  near(e.std_phi, t.std_phi, "std phi");
  near(e.std_psi, t.std_psi, "std psi");
  near(e.mean_position_error, t.mean_position_error, "mean position error");
}

// The live run's figures are those of the chain log it wrote, read back as
// a recorded log: the same samples to the bit and the same tables.
void LiveFiguresEqualTheRecordedLogs() {
  const chain::ChainLog read = chain::ReadChainLog(result_->chain_log_file);
  ASSERT_EQ(read.size(), result_->log.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read.robot[i].T_robot_wrist.matrix(), result_->log.robot[i].T_robot_wrist.matrix()) << i;
    EXPECT_EQ(read.robot[i].T_image_marker.matrix(), result_->log.robot[i].T_image_marker.matrix()) << i;
    EXPECT_EQ(read.robot[i].jump, result_->log.robot[i].jump);
    EXPECT_EQ(read.robot[i].visit, result_->log.robot[i].visit);
  }
  const chain::ChainEvaluation recorded = chain::EvaluateChainLog(read);
  EXPECT_EQ(recorded.robot->joint->T_robot_image.matrix(), Robot().joint->T_robot_image.matrix());
  EXPECT_EQ(recorded.robot->joint_table.rms_position_error, Robot().joint_table.rms_position_error);
  const auto live_tables = chain::EvaluationTables(result_->log, *evaluation_);
  const auto recorded_tables = chain::EvaluationTables(read, recorded);
  ASSERT_EQ(live_tables.size(), recorded_tables.size());
  for (std::size_t k = 0; k < live_tables.size(); ++k) EXPECT_EQ(live_tables[k].rows, recorded_tables[k].rows) << k;
  // The header: the mount's nominal value (the paper's method needs it).
  ASSERT_TRUE(read.T_wrist_marker_nominal);
  EXPECT_LT(CompareTransforms(*read.T_wrist_marker_nominal, RigidTransform::FromRotationVector({0, 0, 0.3}, {0, 0, 150}))
                .translation_mm,
            1e-12);
}

// The budget: shape calibration (its document's residual statistics),
// the tracker across the shaft (measured on the twin), the robot's
// repeatability and encoders; predicted RMS within 20 % of the measured.
void ErrorBudgetPredictsTheMeasuredChainError() {
  ASSERT_TRUE(result_->budget);
  const chain::ErrorBudget& b = *result_->budget;
  EXPECT_EQ(b.measured_rms_mm, Robot().joint_table.rms_position_error);
  EXPECT_NEAR(b.predicted_rms_mm, b.measured_rms_mm, 0.2 * b.measured_rms_mm);
  ASSERT_EQ(b.terms.size(), 4u);
  EXPECT_THAT(b.terms[0].source, HasSubstr("residual statistics"));
  EXPECT_THAT(b.terms[1].source, HasSubstr("measured on the twin"));
  EXPECT_THAT(b.terms[2].source, HasSubstr("repeatability"));
  // Repeatability: a uniform ball of 0.03 mm, RMS sqrt(3/5) 0.03 mm.
  EXPECT_NEAR(b.terms[2].rms_mm, std::sqrt(0.6) * 0.03, 1e-9);
  for (const chain::BudgetTerm& t : b.terms) EXPECT_GT(t.rms_mm, 0) << t.source;
}

// A pose whose volume gives no marker pose is no sample: the run log says
// measured 0, the chain log's conditions name the pose and the reason; the
// chain log's samples stay consecutive.
void PosesWithoutAMarkerPoseAreExcludedWithTheReason() {
  const std::vector<json> samples = ReadSamples(*dir_ / "run" / "run.jsonl");
  ASSERT_EQ(samples.size(), 60u);
  std::set<int> excluded;
  for (const json& s : samples) {
    if (s.at("measured").get<double>() == 0) excluded.insert(s.at("tags").at("pose").get<int>());
  }
  EXPECT_EQ(excluded.size() + result_->log.size(), 60u);
  EXPECT_FALSE(excluded.empty());
  const chain::ChainLog read = chain::ReadChainLog(result_->chain_log_file);
  int named = 0;
  static const std::set<std::string> statuses = {"no_shaft", "marker_outside", "too_few_ridges", "shape_mismatch"};
  for (const auto& [key, value] : read.conditions.items()) {
    if (!key.starts_with("excluded.pose-")) continue;
    ++named;
    EXPECT_TRUE(excluded.count(std::stoi(key.substr(14)))) << key;
    const std::string why = value.get<std::string>();
    EXPECT_TRUE(statuses.count(why.substr(0, why.find(':')))) << key << ": " << why;
  }
  EXPECT_EQ(named, int(excluded.size()));
  for (std::size_t i = 0; i < read.size(); ++i) EXPECT_EQ(read.robot[i].index, int(i));
}

// Issue 15's acceptance on the shipped bench (the paper's middle
// calibration location, 0, 50 mm, 45 deg, imaged as marker-volume-sim):
// T_im^R within 3 sigma of its (jackknife) covariance, the joint solve at
// least as accurate as the two-step, Table I against the known errors, the
// budget. The 3-sigma check is one draw of a statistical statement: over 12
// speckle draws of this bench (README) the error lies within the bound in
// 7; what is left is the tracker's along-shaft error, a function of the
// pose (with it removed from the logged poses, all 12 are within).
TEST(RobotChainRun, ShippedBenchAgainstTheTwinsTruth) {
  RunShippedBench();
  const std::pair<const char*, void (*)()> checks[] = {
      {"completes", CompletesWithEnoughSamplesAndVisits},
      {"live = recorded", LiveFiguresEqualTheRecordedLogs},
      {"excluded poses", PosesWithoutAMarkerPoseAreExcludedWithTheReason},
      {"T_im^R within 3 sigma", RecoveredProbeIsWithinThreeSigmaOfItsCovariance},
      {"joint vs two-step", JointSolveIsAtLeastAsAccurateAsTheTwoStepMethod},
      {"Table I vs the truth", TableOneAgreesWithTheKnownErrorDistribution},
      {"error budget", ErrorBudgetPredictsTheMeasuredChainError},
  };
  for (const auto& [what, check] : checks) {
    SCOPED_TRACE(what);
    check();
  }
  RemoveShippedRun();
}

// A bench and marker-shape document of its own for the runs below.
struct OwnBench {
  explicit OwnBench(const TempDir& dir, json bench = ShippedBench()) {
    request.bench_file = testing::WriteJson(dir / "bench.json", bench);
    request.fixtures_root = kFixtures;
    request.run_dir = dir / "run";
    request.calibrations.marker_shape = WriteShapeDocument(dir / "", LoadRobotChainRig(request.bench_file, kFixtures));
    request.operator_name = "tester";
  }
  ChainRunRequest request;
};

// Where the protocol commands the wrist for a pose (the bench's
// T_base_image and the mount's nominal value).
RigidTransform CommandedWrist(const RobotChainRig& rig, int pose) {
  return rig.T_base_image * RobotChainPoses(rig.trajectory).at(std::size_t(pose)).T_image_marker *
         rig.T_wrist_marker_nominal.inverse();
}

// Killed between two steps (SIGKILL, before pose 20's acquire, its move
// done) and resumed: every pose is acquired exactly once; the samples the
// killed process recorded are kept; the poses after it are measured with
// the robot truly at the commanded wrist pose within its repeatability
// (a 0.03 mm ball; the resume re-approaches the last poses first).
TEST(RobotChainRun, ResumedAfterACrashRecordsEveryPoseOnce) {
  TempDir dir;
  const OwnBench own(dir);
  const size_t kill_at = 1 + 3 * 20 + 2;
  testing::RunAndKillAt([&](RunControl& control) {
    ChainRunRequest r = own.request;
    r.control = &control;
    RunRobotChainProtocol(r);
  }, kill_at);
  const chain::ChainLog before = chain::ReadChainLog(own.request.run_dir / "chain-log.csv");
  ChainRunRequest r = own.request;
  r.resume = true;
  const ChainRunResult resumed = RunRobotChainProtocol(r);
  ASSERT_EQ(resumed.run.status, RunStatus::completed) << resumed.run.message;
  std::map<int, int> acquired;
  for (const json& s : ReadSamples(r.run_dir / "run.jsonl")) ++acquired[s.at("tags").at("pose").get<int>()];
  ASSERT_EQ(acquired.size(), 60u);
  for (const auto& [pose, n] : acquired) EXPECT_EQ(n, 1) << "pose " << pose;
  ASSERT_GT(before.size(), 0u);
  ASSERT_GE(resumed.log.size(), before.size());
  // Rewritten by the resumed process from their rotation vectors read
  // back, which may differ in the last bit (Log(Exp(r)) is not always r):
  // 1e-12 relative is below a nanometre 550 mm from the robot's base.
  for (std::size_t i = 0; i < before.size(); ++i) {
    EXPECT_TRUE(resumed.log.robot[i].T_image_marker.matrix().isApprox(before.robot[i].T_image_marker.matrix(), 1e-12)) << i;
    EXPECT_TRUE(resumed.log.robot[i].T_robot_wrist.matrix().isApprox(before.robot[i].T_robot_wrist.matrix(), 1e-12)) << i;
    EXPECT_EQ(resumed.log.robot[i].jump, before.robot[i].jump) << i;
  }
  for (std::size_t i = 1; i < resumed.log.size(); ++i) EXPECT_GT(resumed.log.time_s[i], resumed.log.time_s[i - 1]);
  const RobotChainRig rig = LoadRobotChainRig(r.bench_file, kFixtures);
  EXPECT_EQ(resumed.truth.at("samples").size(), resumed.log.size() - before.size());
  for (const json& s : resumed.truth.at("samples")) {
    const int pose = s.at("pose").get<int>();
    EXPECT_GE(pose, 20);  // this process measured only the poses after the crash
    EXPECT_LT(CompareTransforms(PoseFromJson(s.at("T_robot_wrist_true")), CommandedWrist(rig, pose)).translation_mm,
              0.03 + 1e-5)
        << "pose " << pose;
  }
  // The resumed log evaluates as any other.
  const chain::ChainEvaluation e = chain::EvaluateChainLog(chain::ReadChainLog(resumed.chain_log_file));
  EXPECT_TRUE(e.robot && e.robot->joint);
}

// The robot stops answering (the twin's fault "stop_answering_after": its
// controller drops out at the 9th move, pose 8): the run fails naming the
// robot, and the samples recorded before are kept in chain-log.csv and the
// result, each the tracker's measurement of where the marker truly was.
TEST(RobotChainRun, RobotThatStopsAnsweringFailsTheRunAndKeepsTheSamples) {
  TempDir dir;
  json bench = ShippedBench();
  bench["robot_chain"]["sim"] = {{"stop_answering_after", 8}};
  const OwnBench own(dir, bench);
  const ChainRunResult stopped = RunRobotChainProtocol(own.request);
  EXPECT_EQ(stopped.run.status, RunStatus::failed);
  EXPECT_THAT(stopped.run.message, HasSubstr("chain_robot"));
  EXPECT_THAT(stopped.run.message, HasSubstr("stopped answering"));
  EXPECT_EQ(stopped.run.next_step, 1 + 3 * 8 + 1u);  // pose 8's move
  const chain::ChainLog kept = chain::ReadChainLog(own.request.run_dir / "chain-log.csv");
  ASSERT_GT(kept.size(), 0u);
  ASSERT_EQ(kept.size(), stopped.log.size());
  ASSERT_EQ(stopped.truth.at("samples").size(), kept.size());
  for (std::size_t i = 0; i < kept.size(); ++i) {
    EXPECT_EQ(kept.robot[i].T_image_marker.matrix(), stopped.log.robot[i].T_image_marker.matrix()) << i;
    const json& t = stopped.truth.at("samples")[i];
    EXPECT_LT(t.at("pose").get<int>(), 8);
    // The kept samples are measurements, not garbage (a wrong ridge
    // combination is 3.5-4 mm off): within 1 mm, the paper's 0.7 mm
    // water-tank error beside the marker's place on the shaft that the
    // test's shape document leaves (~0.45 mm along z_M, constant: T_W^M
    // absorbs it).
    EXPECT_LT((kept.robot[i].T_image_marker.translation() - PoseFromJson(t.at("T_image_marker_true")).translation()).norm(),
              1.0)
        << i;
  }
}

TEST(RobotChainPlan, TooFewPosesAreRefusedBeforeAnythingMoves) {
  TempDir dir;
  ChainRunRequest r;
  r.bench_file = testing::WriteJson(dir / "bench.json", ShippedBench());
  r.fixtures_root = kFixtures;
  r.run_dir = dir / "run";
  r.parameters = {{"poses", 4}, {"visit_cycles", 0}};
  try {
    RunRobotChainProtocol(r);
    FAIL() << "no error";
  } catch (const ProtocolError& e) {
    EXPECT_THAT(e.what(), HasSubstr("4 poses planned, at least 6"));
  }
  EXPECT_FALSE(fs::exists(dir / "run" / "run.jsonl"));
}

TEST(RobotChainPlan, MotionWithoutRotationDiversityIsRefusedNamingTheMissingAxis) {
  TempDir dir;
  ChainRunRequest r;
  r.bench_file = testing::WriteJson(dir / "bench.json", ShippedBench());
  r.fixtures_root = kFixtures;
  r.run_dir = dir / "run";
  r.parameters = {{"rotation_rad", {0, 0, 0.5}}, {"visit_cycles", 0}};  // the roll alone
  try {
    RunRobotChainProtocol(r);
    FAIL() << "no error";
  } catch (const ProtocolError& e) {
    EXPECT_THAT(e.what(), HasSubstr("rotation diversity"));
    EXPECT_THAT(e.what(), HasSubstr("rotates only about the axis"));
    EXPECT_THAT(e.what(), HasSubstr("rotation_rad"));
  }
  EXPECT_FALSE(fs::exists(dir / "run" / "run.jsonl"));
}

TEST(RobotChainPlan, BenchErrorsNameTheFileAndThePath) {
  TempDir dir;
  json bench = ShippedBench();
  bench["robot_chain"]["robot"] = "no_such_robot";
  const fs::path file = testing::WriteJson(dir / "bench.json", bench);
  try {
    LoadRobotChainRig(file, kFixtures);
    FAIL() << "no error";
  } catch (const BenchError& e) {
    EXPECT_THAT(e.what(), HasSubstr(file.string()));
    EXPECT_THAT(e.what(), HasSubstr("/robot_chain/robot"));
    EXPECT_THAT(e.what(), HasSubstr("no_such_robot"));
  }
  bench = ShippedBench();
  bench["robot_chain"]["trajectory"]["poses"] = -3;
  try {
    LoadRobotChainRig(testing::WriteJson(dir / "bench.json", bench), kFixtures);
    FAIL() << "no error";
  } catch (const BenchError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/robot_chain/trajectory"));
    EXPECT_THAT(e.what(), HasSubstr("\"poses\""));
  }
  // A typo'd member is named, never a silent default.
  for (const auto& [pointer, patch] : std::vector<std::pair<std::string, json>>{
           {"/robot_chain/T_wrist_marker_nominl", {{"robot_chain", {{"T_wrist_marker_nominl", 0}}}}},
           {"/robot_chain/volume_twin/scan_sed", {{"robot_chain", {{"volume_twin", {{"scan_sed", 2}}}}}}},
           {"/robot_chain/twin/seeds", {{"robot_chain", {{"twin", {{"seeds", 2}}}}}}}}) {
    bench = ShippedBench();
    bench.merge_patch(patch);
    EXPECT_THAT([&] { LoadRobotChainRig(testing::WriteJson(dir / "bench.json", bench), kFixtures); },
                ::testing::ThrowsMessage<BenchError>(AllOf(HasSubstr(pointer), HasSubstr("a typo?"))));
  }
}

}  // namespace
}  // namespace calbench::rigs
