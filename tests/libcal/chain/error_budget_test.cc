#include "libcal/chain/error_budget.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace calbench::chain {
namespace {

// A linear model propagates exactly: J Sigma J^T with J the model's matrix.
TEST(ErrorBudget, LinearModelPropagatesExactly) {
  Eigen::MatrixXd A(2, 3);
  A << 1, 2, 0, -1, 0.5, 3;
  Eigen::MatrixXd S(3, 3);
  S << 0.04, 0.01, 0, 0.01, 0.09, -0.02, 0, -0.02, 0.25;
  const SampleModel model = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return A * x; };
  const Eigen::MatrixXd C = PropagateSource(model, Eigen::Vector3d(1, -2, 0.5), S);
  EXPECT_LT((C - A * S * A.transpose()).norm(), 1e-12);
}

// A point rotated by an uncertain angle at 50 mm: the first-order spread
// matches the Monte-Carlo spread of the model to 2 % (the sampling error of
// 20000 draws is 0.5 %; the angle's 1e-2 rad sigma keeps the second-order
// term below 1e-4 relative).
TEST(ErrorBudget, MatchesMonteCarloOfARotatedPoint) {
  const double sigma = 0.01;
  const SampleModel model = [](const Eigen::VectorXd& a) -> Eigen::VectorXd {
    return Eigen::Vector2d(50 * std::cos(a(0)), 50 * std::sin(a(0)));
  };
  Eigen::VectorXd a0(1);
  a0 << 0.3;
  const Eigen::MatrixXd S = Eigen::MatrixXd::Constant(1, 1, sigma * sigma);
  const double predicted = std::sqrt(PropagateSource(model, a0, S).trace());
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, sigma);
  double sum = 0;
  const int draws = 20000;
  for (int i = 0; i < draws; ++i) {
    Eigen::VectorXd a = a0;
    a(0) += n(rng);
    sum += (model(a) - model(a0)).squaredNorm();
  }
  EXPECT_NEAR(predicted, std::sqrt(sum / draws), 0.02 * predicted);
  // Central differences with h = sigma / 10 are exact up to h^2 / 6 relative.
  EXPECT_NEAR(predicted, 50 * sigma, 50 * sigma * 1e-6);
}

TEST(ErrorBudget, TermsAddInQuadratureAndSizesAreChecked) {
  const auto a = MakeBudgetTerm("camera", true, {Eigen::MatrixXd::Identity(2, 2) * 0.5});  // trace 1
  const auto b = MakeBudgetTerm("noise", false, {Eigen::MatrixXd::Identity(2, 2) * 4, Eigen::MatrixXd::Identity(2, 2) * 0});
  EXPECT_DOUBLE_EQ(a.rms_mm, 1.0);
  EXPECT_DOUBLE_EQ(b.rms_mm, 2.0);  // mean trace (8 + 0) / 2
  const auto budget = MakeErrorBudget("x", {a, b}, 2.1);
  EXPECT_NEAR(budget.predicted_rms_mm, std::sqrt(5.0), 1e-12);
  const SampleModel model = [](const Eigen::VectorXd& x) -> Eigen::VectorXd { return x; };
  EXPECT_THROW(PropagateSource(model, Eigen::Vector2d(0, 0), Eigen::MatrixXd::Identity(3, 3)), std::invalid_argument);
}

}  // namespace
}  // namespace calbench::chain
