// ISO 230-2:2014, "Test code for machine tools - Part 2: Determination of
// accuracy and repeatability of positioning of numerically controlled axes".
// Pure computation: test-cycle generation and evaluation of the figures.
//
// Notation (clause 3 of the standard), for target i = 1..m, cycle j = 1..n,
// approach direction up (increasing position) or down:
//   P_i      target position
//   P_ij     actual (measured) position reached at the j-th approach to P_i
//   x_ij     positional deviation  x_ij = P_ij - P_i
//
// All positions and figures share one unit (the caller's; calbench uses mm).
#pragma once

#include <span>
#include <vector>

namespace calbench::accuracy {

enum class Approach { up, down };

// One stop of the standard test cycle (clause 4.3, "linear cycle"): within
// each cycle, approach P_1..P_m going up, overrun beyond P_m, then
// P_m..P_1 going down and overrun below P_1, so every target is reached from
// both sides and each reversal happens outside the measured range.
struct CycleStop {
  int cycle = 0;          // 0-based j
  int target = -1;        // 0-based i; -1 for an overrun (reversal) point
  Approach approach = Approach::up;
  double position = 0;    // P_i or the overrun position
};

// Targets spread over [first, last], m >= 2. Interior targets are offset
// from the uniform grid by up to +-pitch/4 (fixed, documented pattern) as
// clause 4.3.2 asks, so periodic errors (screw pitch, encoder period) are not
// sampled at the same phase everywhere.
std::vector<double> Iso230Targets(double first, double last, int count);

// The stops of `cycles` bidirectional cycles over sorted `targets`, with
// `overrun` beyond each end (the standard's typical value is a few mm). The
// first stop is the overrun below P_1, so P_1 is approached upward.
std::vector<CycleStop> Iso230Cycle(std::span<const double> targets, int cycles, double overrun);

// Deviations x_ij of target i, approach up and down, j = 1..n.
struct TargetDeviations {
  double target = 0;  // P_i
  std::vector<double> up, down;
};

// Per-target statistics.
struct TargetFigures {
  double target = 0;
  double mean_up = 0, mean_down = 0;  // x̄↑_i, x̄↓_i = (1/n) sum_j x_ij
  double mean = 0;                    // x̄_i = (x̄↑_i + x̄↓_i) / 2
  double reversal = 0;                // B_i = x̄↑_i - x̄↓_i
  double s_up = 0, s_down = 0;        // s_i = sqrt(1/(n-1) sum_j (x_ij - x̄_i)^2)
  double repeatability_up = 0;        // R↑_i = 4 s↑_i
  double repeatability_down = 0;      // R↓_i = 4 s↓_i
  double repeatability = 0;           // R_i = max(2s↑_i + 2s↓_i + |B_i|, R↑_i, R↓_i)
};

// Axis figures (clause 3.3, ISO 230-2:2014 definitions).
struct AxisFigures {
  std::vector<TargetFigures> targets;
  double reversal = 0;                  // B   = max_i |B_i|
  double mean_reversal = 0;             // B̄   = (1/m) sum_i B_i
  double repeatability_up = 0;          // R↑  = max_i R↑_i
  double repeatability_down = 0;        // R↓  = max_i R↓_i
  double repeatability = 0;             // R   = max_i R_i
  double systematic_up = 0;             // E↑  = max x̄↑_i - min x̄↑_i
  double systematic_down = 0;           // E↓  = max x̄↓_i - min x̄↓_i
  double systematic = 0;                // E   = max(x̄↑_i, x̄↓_i) - min(x̄↑_i, x̄↓_i)
  double mean_bidirectional = 0;        // M   = max x̄_i - min x̄_i
  double accuracy_up = 0;               // A↑  = max(x̄↑_i + 2s↑_i) - min(x̄↑_i - 2s↑_i)
  double accuracy_down = 0;             // A↓  = max(x̄↓_i + 2s↓_i) - min(x̄↓_i - 2s↓_i)
  double accuracy = 0;                  // A   = max(x̄↑_i + 2s↑_i, x̄↓_i + 2s↓_i)
                                        //     - min(x̄↑_i - 2s↑_i, x̄↓_i - 2s↓_i)
};

// Evaluates the figures. Requires m >= 2 targets, each with the same n >= 2
// deviations in both directions; throws std::invalid_argument otherwise.
AxisFigures EvaluateIso230(std::span<const TargetDeviations> data);

}  // namespace calbench::accuracy
