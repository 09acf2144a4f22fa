#include "libcal/chain/error_budget.h"

#include <cmath>
#include <stdexcept>

namespace calbench::chain {

Eigen::MatrixXd PropagateSource(const SampleModel& model, const Eigen::VectorXd& estimate,
                                const Eigen::MatrixXd& covariance, const Eigen::VectorXd& steps) {
  const Eigen::Index n = estimate.size();
  if (covariance.rows() != n || covariance.cols() != n)
    throw std::invalid_argument("error budget: a covariance of " + std::to_string(covariance.rows()) + "x" +
                                std::to_string(covariance.cols()) + " for " + std::to_string(n) + " parameters");
  if (steps.size() != 0 && steps.size() != n)
    throw std::invalid_argument("error budget: " + std::to_string(steps.size()) + " steps for " +
                                std::to_string(n) + " parameters");
  const Eigen::VectorXd y0 = model(estimate);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(y0.size(), n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const double h = steps.size() ? steps(k) : std::sqrt(std::max(covariance(k, k), 0.0)) / 10;
    if (!(h > 0)) continue;  // a parameter without variance adds nothing
    Eigen::VectorXd plus = estimate, minus = estimate;
    plus(k) += h;
    minus(k) -= h;
    J.col(k) = (model(plus) - model(minus)) / (2 * h);
  }
  return J * covariance * J.transpose();
}

BudgetTerm MakeBudgetTerm(std::string source, bool common, const std::vector<Eigen::MatrixXd>& per_sample) {
  BudgetTerm term{std::move(source), common, 0};
  if (per_sample.empty()) return term;
  double sum = 0;
  for (const auto& c : per_sample) sum += c.trace();
  term.rms_mm = std::sqrt(std::max(sum / double(per_sample.size()), 0.0));
  return term;
}

ErrorBudget MakeErrorBudget(std::string quantity, std::vector<BudgetTerm> terms, double measured_rms_mm) {
  ErrorBudget budget{std::move(quantity), std::move(terms), 0, measured_rms_mm};
  double sum = 0;
  for (const auto& t : budget.terms) sum += t.rms_mm * t.rms_mm;
  budget.predicted_rms_mm = std::sqrt(sum);
  return budget;
}

}  // namespace calbench::chain
