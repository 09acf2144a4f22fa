// The end-to-end error budget of an accuracy protocol: the error predicted
// at the measured point by propagating every calibration's covariance
// (camera intrinsics, camera-to-transducer, image-to-transducer, marker
// shape) and every measurement's noise (edge points, B-mode segmentation,
// robot/stage repeatability), reported beside the measured error.
//
// First order, each source independent of the others: a protocol writes
// its measured point as a function of one source's parameters (the others
// held at their estimates), and PropagateSource takes the central-difference
// Jacobian J of that function and returns J Sigma J^T. A sample's predicted
// error covariance is the sum over sources; the budget's predicted RMS is
// sqrt(mean over samples of trace(sum)), the figure to put beside the
// measured RMS of the same samples.
//
// Calibration errors are common to every sample of a run (a bias), noise is
// drawn anew per sample; the budget keeps the two apart (`common`) because a
// single run sees one draw of the bias: only over many calibrations (the
// twin's Monte Carlo) do the predicted and measured RMS agree in
// expectation.
#pragma once

#include <Eigen/Core>

#include <functional>
#include <string>
#include <vector>

namespace calbench::chain {

// One source's share of the predicted error.
struct BudgetTerm {
  std::string source;  // e.g. "camera intrinsics", "camera-to-transducer", "edge-point noise"
  bool common = false;  // a calibration (one draw per run), not per-sample noise
  double rms_mm = 0;    // sqrt(mean over samples of trace(J Sigma J^T))
};

struct ErrorBudget {
  std::string quantity;  // what the error is, e.g. "needle / image-plane intersection vs segmented point"
  std::vector<BudgetTerm> terms;
  double predicted_rms_mm = 0;  // sqrt(sum of the terms' squares)
  double measured_rms_mm = 0;   // the run's figure for the same quantity
};

// The error vector of one sample as a function of one source's parameters.
using SampleModel = std::function<Eigen::VectorXd(const Eigen::VectorXd& parameters)>;

// J Sigma J^T at `estimate`, J by central differences with per-parameter
// steps (default: sqrt of the parameter's variance / 10, which keeps the
// difference in the linear range of a covariance-sized perturbation;
// parameters with zero variance are skipped). Throws std::invalid_argument
// for a covariance of the wrong size.
Eigen::MatrixXd PropagateSource(const SampleModel& model, const Eigen::VectorXd& estimate,
                                const Eigen::MatrixXd& covariance, const Eigen::VectorXd& steps = {});

// A term from per-sample covariances: rms = sqrt(mean trace).
BudgetTerm MakeBudgetTerm(std::string source, bool common, const std::vector<Eigen::MatrixXd>& per_sample);

// Fills predicted_rms_mm from the terms.
ErrorBudget MakeErrorBudget(std::string quantity, std::vector<BudgetTerm> terms, double measured_rms_mm);

}  // namespace calbench::chain
