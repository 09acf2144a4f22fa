#include "libcal/intrinsics/intrinsics_problem.h"

#include <cmath>

namespace calbench {

Eigen::MatrixXd IntrinsicsSolution::IntrinsicsCovariance() const {
  const auto n = Eigen::Index(model.intrinsics().size());
  if (state_covariance.rows() < n) return {};
  return state_covariance.topLeftCorner(n, n);
}

std::vector<double> IntrinsicsSolution::IntrinsicsSigma() const {
  const Eigen::MatrixXd c = IntrinsicsCovariance();
  std::vector<double> out;
  for (Eigen::Index i = 0; i < c.rows(); ++i) out.push_back(std::sqrt(std::max(0.0, c(i, i))));
  return out;
}

std::vector<int> UsableViews(const IntrinsicsProblem& problem, const IntrinsicsOptions& options) {
  std::vector<int> out;
  for (std::size_t v = 0; v < problem.views.size(); ++v) {
    const BoardDetection& d = problem.views[v].detection;
    if (d.pixels.size() != problem.target.points.size() || d.weights.size() != d.pixels.size()) {
      throw IntrinsicsError("view " + problem.views[v].name + " has " +
                            std::to_string(d.pixels.size()) + " corners, the target " +
                            std::to_string(problem.target.points.size()));
    }
    if (d.NumValid() >= options.min_corners_per_view) out.push_back(int(v));
  }
  if (int(out.size()) < options.min_views) {
    throw IntrinsicsError("only " + std::to_string(out.size()) + " usable view(s) (with >= " +
                          std::to_string(options.min_corners_per_view) +
                          " corners); need at least " + std::to_string(options.min_views));
  }
  return out;
}

}  // namespace calbench
