#include "libcal/chain/chain_log.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "libcal/chain/evaluation.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/provenance.h"
#include "tests/libcal/chain/chain_sim.h"

namespace calbench::chain {
namespace {

using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

ChainLog SimulatedRobotLog(int samples) {
  test::ChainSimOptions o;
  o.samples = samples;
  const test::ChainTruth t = test::SimulateChain(o);
  ChainLog log;
  log.source = "<live run>";
  log.protocol = ChainProtocol::kRobotChain;
  log.frames = {{"robot", "ur5_base"}, {"image", "us_volume"}};
  log.conditions = {{"medium", "water bath, 21 C"}, {"speed", "5 mm/s"}};
  log.robot = t.samples;
  for (const RobotChainSample& s : t.samples) log.time_s.push_back(s.time_s);
  log.robot[5].jump = true;
  log.robot[7].visit = 2;
  log.T_wrist_marker_nominal = t.T_wrist_marker;
  return log;
}

TEST(ChainLog, CsvAndJsonRoundTripEverySample) {
  const ChainLog log = SimulatedRobotLog(30);
  const ChainLog csv = ParseChainLogCsv(ChainLogCsv(log), "log.csv");
  const ChainLog json = ParseChainLogJson(ChainLogJson(log), "log.json");
  for (const ChainLog* r : {&csv, &json}) {
    ASSERT_EQ(r->robot.size(), log.robot.size());
    EXPECT_EQ(r->frame("robot"), "ur5_base");
    EXPECT_EQ(r->frame("wrist"), "wrist");
    EXPECT_EQ(r->conditions.at("medium"), "water bath, 21 C");
    for (size_t i = 0; i < log.robot.size(); ++i) {
      // Rotation vectors printed with 17 digits: the rotation comes back to
      // a few ulps.
      EXPECT_LT((r->robot[i].T_robot_wrist.matrix() - log.robot[i].T_robot_wrist.matrix()).norm(), 1e-12) << i;
      EXPECT_LT((r->robot[i].T_image_marker.matrix() - log.robot[i].T_image_marker.matrix()).norm(), 1e-12);
      EXPECT_EQ(r->robot[i].jump, log.robot[i].jump);
      EXPECT_EQ(r->robot[i].visit, log.robot[i].visit);
    }
    ASSERT_TRUE(r->T_wrist_marker_nominal);
  }
}

TEST(ChainLog, RecordedLogEvaluatesToTheLiveRunsFigures) {
  // The acceptance: the same protocol evaluated from its recorded log
  // gives the live run's figures. A live run evaluates the log it records
  // (one function, EvaluateChainLog), so the CSV and JSON forms of a log
  // give identical figures, and the in-memory samples agree to rounding.
  const ChainLog live = SimulatedRobotLog(60);
  const ChainEvaluation a = EvaluateChainLog(live);
  const ChainEvaluation b = EvaluateChainLog(ParseChainLogCsv(ChainLogCsv(live), "run.csv"));
  const ChainEvaluation c = EvaluateChainLog(ParseChainLogJson(ChainLogJson(live), "run.json"));
  ASSERT_TRUE(a.robot && b.robot && c.robot && a.robot->joint && b.robot->joint && c.robot->joint);
  EXPECT_EQ(b.robot->joint_table.mean_position_error, c.robot->joint_table.mean_position_error);
  EXPECT_EQ(b.robot->joint_table.std_theta, c.robot->joint_table.std_theta);
  EXPECT_EQ(b.robot->two_step_table.rms_position_error, c.robot->two_step_table.rms_position_error);
  EXPECT_NEAR(a.robot->joint_table.mean_position_error, b.robot->joint_table.mean_position_error, 1e-9);
  EXPECT_NEAR(a.robot->joint_table.std_theta, b.robot->joint_table.std_theta, 1e-9);
  EXPECT_NEAR(a.robot->two_step_table.rms_position_error, b.robot->two_step_table.rms_position_error, 1e-9);
  EXPECT_THAT(b.robot->joint->excluded_jumps, ::testing::ElementsAre(5));
}

TEST(ChainLog, UnitsAreConverted) {
  const std::string csv =
      "# protocol: pivot\n# units: length=cm angle=deg\n"
      "sample,time_s,tracker_tx,tracker_ty,tracker_tz,tracker_rx,tracker_ry,tracker_rz\n"
      "0,0,1,2,3,0,0,90\n";
  const ChainLog log = ParseChainLogCsv(csv, "p.csv");
  ASSERT_EQ(log.pivot.size(), 1u);
  EXPECT_LT((log.pivot[0].T_tracker_needle.translation() - Eigen::Vector3d(10, 20, 30)).norm(), 1e-12);
  EXPECT_NEAR(log.pivot[0].T_tracker_needle.rotation_vector().z(), M_PI / 2, 1e-12);
}

std::string PivotCsv(const std::string& rows, const std::string& header = "# protocol: pivot\n# units: length=mm angle=rad\n") {
  return header + "sample,time_s,tracker_tx,tracker_ty,tracker_tz,tracker_rx,tracker_ry,tracker_rz\n" + rows;
}

TEST(ChainLog, AGapInTheSampleNumbersIsNamedWithItsLine) {
  const std::string csv = PivotCsv("0,0,1,2,3,0,0,0\n1,0.1,1,2,3,0,0,0\n4,0.4,1,2,3,0,0,0\n");
  EXPECT_THAT([&] { ParseChainLogCsv(csv, "gap.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr(
                  "gap.csv: line 6: sample 4 follows sample 1: the log has a gap (2 sample(s) missing)")));
}

TEST(ChainLog, AnEmptyValueIsAGapInThatSample) {
  const std::string csv = PivotCsv("0,0,1,2,3,0,0,0\n1,0.1,1,,3,0,0,0\n");
  EXPECT_THAT([&] { ParseChainLogCsv(csv, "e.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("e.csv: line 5: tracker_ty is empty: the log has a gap at sample 1")));
  nlohmann::json j = {{"protocol", "pivot"},
                      {"units", {{"length", "mm"}, {"angle", "rad"}}},
                      {"samples", {{{"sample", 0}, {"time_s", 0}, {"tracker_tx", 1}, {"tracker_ty", nullptr},
                                    {"tracker_tz", 0}, {"tracker_rx", 0}, {"tracker_ry", 0}, {"tracker_rz", 0}}}}};
  EXPECT_THAT([&] { ParseChainLogJson(j, "e.json"); },
              ThrowsMessage<ChainLogError>(HasSubstr("e.json: /samples/0: tracker_ty is empty")));
}

TEST(ChainLog, BadHeadersAndValuesAreNamed) {
  EXPECT_THAT([&] { ParseChainLogCsv(PivotCsv("0,0,1,2,3,0,0,0\n", "# protocol: pivot\n"), "u.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("u.csv: no length unit stated")));
  EXPECT_THAT([&] { ParseChainLogCsv(PivotCsv("0,0,1,2,3,0,0,0\n", "# protocol: wobble\n# units: length=mm angle=rad\n"), "p.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("p.csv: line 1: unknown protocol \"wobble\"")));
  EXPECT_THAT([&] { ParseChainLogCsv(PivotCsv("0,0,1,x,3,0,0,0\n"), "n.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("n.csv: line 4: tracker_ty \"x\" is not a finite number")));
  EXPECT_THAT([&] { ParseChainLogCsv(PivotCsv("0,0,1,3,0,0,0\n"), "f.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("f.csv: line 4: 7 fields where the column names at f.csv: line 3 have 8")));
  EXPECT_THAT([&] { ParseChainLogCsv(PivotCsv("0,1,1,2,3,0,0,0\n1,0.5,1,2,3,0,0,0\n"), "t.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("t.csv: line 5: time_s")));
  EXPECT_THAT([&] { ParseChainLogCsv(PivotCsv("0,0,1,2,3,0,0,0\n", "# protocol: pivot\n# units: length=mm angle=rad\n# frames: tracker=cam needle=cam\n"), "d.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("d.csv: frames needle and tracker are both named \"cam\"")));
  EXPECT_THAT([&] { ParseChainLogCsv(PivotCsv("0,0,1,2,3,0,0,0\n", "# protocol: pivot\n# units: length=mm angle=rad\n# frames: robot=base\n"), "w.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("w.csv: frame role \"robot\" is not one of the pivot protocol's: tracker, needle")));
  EXPECT_THAT([&] { ParseChainLogCsv("# protocol: robot-chain\n# units: length=mm angle=rad\nsample,time_s\n0,0\n", "r.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("r.csv: line 4: no robot_tx value")));
}

TEST(ChainLog, EvaluationDocumentIsValidAndCarriesTheFigures) {
  const ChainLog log = SimulatedRobotLog(60);
  const ChainEvaluation e = EvaluateChainLog(log);
  const CalibrationDocument doc = MakeChainEvaluationDocument(log, e, MakeProvenance({.tool = "chain-test"}));
  // Round trip through the validating reader.
  const CalibrationDocument back = ParseDocument(SerializeDocument(doc), "doc");
  EXPECT_EQ(back.kind, DocumentKind::kChainEvaluation);
  const NamedTransform* T = back.FindTransform("T_ur5_base_us_volume");
  ASSERT_NE(T, nullptr);
  ASSERT_TRUE(T->covariance);
  EXPECT_TRUE(back.results.at("joint").at("table_I").contains("std_theta_rad"));
  EXPECT_EQ(back.results.at("test_conditions").at("speed"), "5 mm/s");
  EXPECT_NEAR(back.residuals.at(0).mean, e.robot->joint_table.mean_position_error, 1e-12);
  const std::vector<FigureTable> tables = EvaluationTables(log, e);
  ASSERT_GE(tables.size(), 2u);
  EXPECT_THAT(tables[0].caption, HasSubstr("TABLE I"));
  EXPECT_EQ(tables[0].rows.size(), 2u);  // two-step and joint
}

TEST(ChainLog, DegenerateLogWithoutNominalMountIsNamedWithTheFile) {
  test::ChainSimOptions o;
  o.samples = 30;
  o.wrist_roll_only = true;
  ChainLog log;
  log.source = "roll.csv";
  log.robot = test::SimulateChain(o).samples;
  for (const RobotChainSample& s : log.robot) log.time_s.push_back(s.time_s);
  EXPECT_THAT([&] { EvaluateChainLog(log); },
              ThrowsMessage<ChainInputError>(HasSubstr("roll.csv: poses without rotation diversity")));
  // With the nominal mount the paper's method still runs and says why the joint one could not.
  log.T_wrist_marker_nominal = test::SimulateChain(o).T_wrist_marker;
  const ChainEvaluation e = EvaluateChainLog(log);
  EXPECT_FALSE(e.robot->joint);
  EXPECT_THAT(e.robot->joint_unavailable, HasSubstr("rotation diversity"));
}

TEST(ChainLog, GridLogCarriesThePlatePoseAndLayout) {
  const std::string csv =
      "# protocol: grid\n# units: length=mm angle=rad\n# frames: camera=cam0 plate=grid_plate\n"
      "# T_camera_plate: 10 -5 200 0 0 1.5707963267948966\n# grid_rows: 2\n# grid_cols: 3\n"
      "# grid_pitch: 10\n# grid_origin: 5 5 0\n# condition.operator_note: tip placed by hand\n"
      "sample,time_s,hole_row,hole_col,tip_x,tip_y,tip_z\n"
      "0,0,0,0,5,0,200\n1,1,0,2,5.3,20,200\n2,2,1,1,-5,10.4,200\n";
  const ChainLog log = ParseChainLogCsv(csv, "grid.csv");
  EXPECT_EQ(log.frame("plate"), "grid_plate");
  EXPECT_EQ(log.layout.rows, 2);
  EXPECT_EQ(log.layout.cols, 3);
  // Hole (0, 2) at (25, 5, 0) in the plate, rotated 90 deg about z: (-5, 25, 0) + (10, -5, 200).
  const ChainEvaluation e = EvaluateChainLog(log);
  ASSERT_TRUE(e.grid);
  EXPECT_LT((e.grid->holes[1] - Eigen::Vector3d(5, 20, 200)).norm(), 1e-9);
  EXPECT_NEAR(e.grid->errors[0].norm(), 0, 1e-9);
  EXPECT_NEAR(e.grid->errors[1].norm(), 0.3, 1e-9);
  EXPECT_NEAR(e.grid->errors[2].norm(), 0.4, 1e-9);
  EXPECT_NEAR(e.grid->error.rms, std::sqrt((0.09 + 0.16) / 3), 1e-9);
  // The same log through JSON.
  const ChainEvaluation j = EvaluateChainLog(ParseChainLogJson(ChainLogJson(log), "grid.json"));
  EXPECT_EQ(j.grid->error.rms, EvaluateChainLog(ParseChainLogCsv(ChainLogCsv(log), "g.csv")).grid->error.rms);
  EXPECT_EQ(ChainLogJson(log).at("samples").at(1).at("hole_col").dump(), "2");
  // The grid needs its plate pose.
  const std::string no_plate = "# protocol: grid\n# units: length=mm angle=rad\nsample,time_s,hole_row,hole_col,tip_x,tip_y,tip_z\n0,0,0,0,0,0,0\n";
  EXPECT_THAT([&] { ParseChainLogCsv(no_plate, "np.csv"); },
              ThrowsMessage<ChainLogError>(HasSubstr("np.csv: the grid protocol needs the marker plane's pose T_camera_plate")));
}

}  // namespace
}  // namespace calbench::chain
