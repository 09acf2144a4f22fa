// One RANSAC for every model (COLMAP's pattern). An Estimator declares
//
//   using X_t = ...;                          // one sample (a point, a match)
//   using M_t = ...;                          // the model
//   static constexpr int kMinNumSamples = N;  // minimal set size
//   static std::vector<M_t> Estimate(const std::vector<X_t>& samples);
//   static void Residuals(const std::vector<X_t>& samples, const M_t& model,
//                         std::vector<double>* squared_residuals);
//
// Estimate must accept kMinNumSamples samples (the minimal solver) and any
// larger set (the least-squares refit on the inliers).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

namespace calbench {

struct RansacOptions {
  double max_error = 1.0;     // inlier threshold on the residual (not squared)
  double confidence = 0.999;  // stop once an all-inlier sample is this likely
  int min_num_trials = 10;
  int max_num_trials = 10000;
  std::uint64_t seed = 0;     // deterministic by default
};

template <typename Estimator>
struct RansacReport {
  bool success = false;
  int num_trials = 0;
  std::size_t num_inliers = 0;
  typename Estimator::M_t model{};
  std::vector<char> inlier_mask;
};

template <typename Estimator>
class Ransac {
 public:
  using X_t = typename Estimator::X_t;
  using M_t = typename Estimator::M_t;

  explicit Ransac(const RansacOptions& options) : options_(options) {}

  RansacReport<Estimator> Estimate(const std::vector<X_t>& samples) const {
    RansacReport<Estimator> report;
    const std::size_t n = samples.size();
    if (n < std::size_t(Estimator::kMinNumSamples)) return report;
    const double max_sq = options_.max_error * options_.max_error;
    std::mt19937_64 rng(options_.seed);
    std::vector<std::size_t> indices(n);
    std::iota(indices.begin(), indices.end(), 0);
    std::vector<X_t> subset(Estimator::kMinNumSamples);
    std::vector<double> residuals;
    int needed_trials = options_.max_num_trials;
    for (int trial = 0; trial < options_.max_num_trials; ++trial) {
      if (trial >= options_.min_num_trials && trial >= needed_trials) break;
      report.num_trials = trial + 1;
      // Partial Fisher-Yates: the first kMinNumSamples indices are a sample.
      for (int k = 0; k < Estimator::kMinNumSamples; ++k) {
        std::uniform_int_distribution<std::size_t> pick(std::size_t(k), n - 1);
        std::swap(indices[std::size_t(k)], indices[pick(rng)]);
        subset[std::size_t(k)] = samples[indices[std::size_t(k)]];
      }
      for (const M_t& model : Estimator::Estimate(subset)) {
        Estimator::Residuals(samples, model, &residuals);
        const std::size_t inliers = std::size_t(std::count_if(
            residuals.begin(), residuals.end(), [&](double r) { return r <= max_sq; }));
        if (inliers > report.num_inliers) {
          report.num_inliers = inliers;
          report.model = model;
          report.success = true;
          needed_trials = RequiredTrials(inliers, n);
        }
      }
    }
    if (report.success) Refine(samples, max_sq, &report);
    return report;
  }

 private:
  int RequiredTrials(std::size_t inliers, std::size_t n) const {
    const double ratio = double(inliers) / double(n);
    const double p_good = std::pow(ratio, Estimator::kMinNumSamples);
    if (p_good >= 1.0) return 0;
    if (p_good <= 0.0) return options_.max_num_trials;
    const double trials = std::log(1 - options_.confidence) / std::log(1 - p_good);
    return int(std::min<double>(trials, options_.max_num_trials));
  }

  // Least-squares refit on the inliers, kept only if it does not lose any.
  static void Refine(const std::vector<X_t>& samples, double max_sq,
                     RansacReport<Estimator>* report) {
    std::vector<double> residuals;
    Estimator::Residuals(samples, report->model, &residuals);
    std::vector<X_t> inliers;
    for (std::size_t i = 0; i < samples.size(); ++i) {
      if (residuals[i] <= max_sq) inliers.push_back(samples[i]);
    }
    const std::vector<M_t> refined = Estimator::Estimate(inliers);
    if (!refined.empty()) {
      Estimator::Residuals(samples, refined.front(), &residuals);
      const std::size_t count = std::size_t(std::count_if(
          residuals.begin(), residuals.end(), [&](double r) { return r <= max_sq; }));
      if (count >= report->num_inliers) {
        report->model = refined.front();
        report->num_inliers = count;
      } else {
        Estimator::Residuals(samples, report->model, &residuals);
      }
    }
    report->inlier_mask.resize(samples.size());
    for (std::size_t i = 0; i < samples.size(); ++i) {
      report->inlier_mask[i] = residuals[i] <= max_sq;
    }
  }

  RansacOptions options_;
};

}  // namespace calbench
