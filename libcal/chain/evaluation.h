// The evaluation of a closed-chain accuracy test, one function for every
// protocol and for both ways a test arrives: a live run fills a ChainLog in
// memory, a recorded log is read into one (chain_log.h); both go through
// EvaluateChainLog, so they give identical figures.
//
// Reporting follows ASTM F2554 (tracking-system accuracy): the error
// statistics (mean, standard deviation, RMS, maximum, 95th percentile)
// with the test conditions as recorded in the log (medium, temperature,
// speed, ...) and the number of samples; the paper's own tables (Table I
// of the marker paper; the needle paper's figures) are reproduced as such.
#pragma once

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "libcal/chain/chain_log.h"
#include "libcal/chain/error_budget.h"
#include "libcal/chain/needle_protocols.h"
#include "libcal/chain/robot_chain.h"
#include "libcal/io/calibration_document.h"

namespace calbench::chain {

struct EvaluationOptions {
  int folds = 5;  // k-fold validation of the joint solve (0: none)
  // The error predicted from the calibrations' covariances: a live run's
  // (rigs::ChainRunResult::budget). A recorded log carries none: without
  // one the figures, tables and document say that no budget was given.
  std::optional<ErrorBudget> budget;
};

struct RobotChainEvaluation {
  // The paper's method: only when the log gives the mount's nominal T_W_M.
  std::optional<ChainSolution> two_step;
  std::vector<SampleError> two_step_errors;
  ChainTable two_step_table;
  // The joint AX = ZB solve; absent when the motion is degenerate for it
  // (joint_unavailable says why) and the two-step method could still run.
  std::optional<ChainSolution> joint;
  std::string joint_unavailable;
  std::vector<SampleError> joint_errors;
  ChainTable joint_table;
  std::optional<CrossValidation> cross_validation;
  std::vector<PoseFigures> iso9283;  // from the preferred solution
  // The solution the figures below prefer: the joint one when there is one.
  const ChainSolution& preferred() const { return joint ? *joint : *two_step; }
  const std::vector<SampleError>& preferred_errors() const { return joint ? joint_errors : two_step_errors; }
  const ChainTable& preferred_table() const { return joint ? joint_table : two_step_table; }
};

struct ChainEvaluation {
  ChainProtocol protocol = ChainProtocol::kRobotChain;
  std::optional<RobotChainEvaluation> robot;
  std::optional<PivotResult> pivot;
  std::optional<StageStepsResult> stage;
  std::optional<GridResult> grid;
  std::optional<ErrorBudget> budget;  // as given in the options
};

// Why an evaluation has no error budget (for the output and the document).
extern const char* const kNoBudgetReason;

// Throws ChainInputError (too few poses, degenerate motion, ...) naming
// log.source.
ChainEvaluation EvaluateChainLog(const ChainLog& log, const EvaluationOptions& options = {});

// A table of figures as the papers print them: text cells, units in the
// header. The app prints them; the report page shows them.
struct FigureTable {
  std::string caption;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};
std::vector<FigureTable> EvaluationTables(const ChainLog& log, const ChainEvaluation& evaluation);

// The evaluation document (kind "chain-evaluation"): frames = the log's,
// transforms = the estimated chain transforms with covariance (robot-chain),
// residuals = the error statistics, results = every figure, the test
// conditions and the outlier handling, and the error budget (each source's
// predicted RMS, predicted against measured; or why there is none).
// Validated by WriteDocument.
CalibrationDocument MakeChainEvaluationDocument(const ChainLog& log, const ChainEvaluation& evaluation,
                                                Provenance provenance);

// The budget as the document records it (results.error_budget), and back:
// `eval-chain evaluate --budget` takes a live run's budget from its
// evaluation document. Throws ChainInputError naming `source` for a
// document without one.
nlohmann::json ErrorBudgetJson(const ErrorBudget& budget);
ErrorBudget ErrorBudgetFromJson(const nlohmann::json& error_budget, const std::string& source);

}  // namespace calbench::chain
