// eval-chain's report folder (--report-dir): one offline HTML page with the
// papers' tables and figures of a chain evaluation: for robot-chain the
// tracking plots of the marker paper's Figs. 20 (x, y, z) and 21 (theta,
// phi, psi), tracker against robot, and the chain error per sample; for
// stage-steps the needle paper's Fig. 11b (segmented against estimated
// intersection points) as an error map; for grid the tip error of every
// hole as a map of the grid; for pivot the residual of every pose.
#pragma once

#include <filesystem>
#include <vector>

#include "libcal/chain/evaluation.h"
#include "libcal/report/figures.h"
#include "libcal/report/html_report.h"

namespace calbench {

// The figures of the page, by file name (pure specs: testable without a display).
struct ChainFigures {
  std::vector<std::pair<std::string, report::PlotSpec>> plots;
  std::vector<std::pair<std::string, report::VectorFieldSpec>> fields;
  std::vector<std::pair<std::string, report::HeatMapSpec>> maps;
  std::vector<std::pair<std::string, report::BarChartSpec>> bars;
};
ChainFigures MakeChainFigures(const chain::ChainLog& log, const chain::ChainEvaluation& evaluation);

// Writes the folder (all or nothing; an existing non-empty one is replaced
// only with force). Needs an X display (rigs::RenderDisplay).
report::ReportWritten WriteChainReport(const std::filesystem::path& dir, const chain::ChainLog& log,
                                       const chain::ChainEvaluation& evaluation, bool force);

}  // namespace calbench
