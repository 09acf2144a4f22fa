// cal-marker analyze: the design analysis of a marker shape (Stoll, Ren,
// Dupont 2012, Sections II-A and III) as numbers, CSV curves and a report
// page (the error factors over theta as Fig. 7, the lower bound on
// ||eps_theta||_inf over the marker length for n = 2..5 as Fig. 16).
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "apps/common/app.h"
#include "libcal/marker/design_analysis.h"
#include "libcal/marker/marker_shape.h"
#include "libcal/report/html_report.h"

namespace calbench::markerapp {

// A shape argument that names neither a readable file nor a fixture id.
class ShapeArgumentError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// SHAPE is a marker-shape JSON file (a path: has a '/' or ends in ".json")
// or a fixture id (fixtures_dir/markers/<id>.json). An unknown id throws
// ShapeArgumentError listing the ids there are; a bad file DocumentError
// naming it.
MarkerShape LoadShapeArgument(const std::string& arg, const std::filesystem::path& fixtures_dir);
// The fixture ids in fixtures_dir/markers, sorted.
std::vector<std::string> MarkerFixtureIds(const std::filesystem::path& fixtures_dir);

struct AnalyzeOptions {
  DesignLimits limits;      // h, s, q (constraints 1-4), optional p, d, e (5-7)
  double omega_theta = 1;   // constant weights of the cost J (eq. 22)
  double omega_t = 1;
  int samples = 4096;       // theta samples of the error-factor curves
};

struct BoundRow {
  int n = 0;
  double bound = 0;              // eqs. (35)-(36) with the empirical h^ correction
  double bound_uncorrected = 0;  // without it
  bool feasible = true;          // false: h^ <= 0, no marker of n ridges fits in h
};

struct ShapeAnalysis {
  ConstraintReport constraints;
  ErrorFactorCurve curve;
  ErrorFactorSummary summary;
  double eps_t_rms = 0, eps_theta_rms = 0;  // over the samples
  double cost_j = 0;                        // eq. (22)
  double arc_length = 0;                    // Omega, eq. (26), mm
  std::vector<BoundRow> bounds;             // n = 2 .. 5 at the limits' h, s, q
};

ShapeAnalysis AnalyseShape(const MarkerShape& shape, const AnalyzeOptions& options);

// The bound of eqs. (35)-(36) at (n, h, s, q).
BoundRow BoundAt(int n, double h, double s, double q);

// The text cal-marker prints (one line each).
std::vector<std::string> AnalysisLines(const MarkerShape& shape, const AnalyzeOptions& options,
                                       const ShapeAnalysis& analysis);

// "theta_rad,eps_t,eps_theta" per sample (inf where f' is parallel to u).
std::string ErrorFactorCsv(const ErrorFactorCurve& curve);
// "n,h_mm,eps_theta_bound,eps_theta_bound_uncorrected" for n = 2..5 over
// the marker lengths of Fig. 16 (feasible ones only), at s and q.
std::string BoundCsv(double s, double q);
// The marker lengths Fig. 16 spans (mm).
std::vector<double> BoundLengths();

// The report page: constraints, error factors (Fig. 7), bound (Fig. 16).
report::HtmlReport AnalysisReport(const MarkerShape& shape, const AnalyzeOptions& options,
                                  const ShapeAnalysis& analysis);

// v with `digits` decimals ("inf" for infinity): apps/common's.
using app::Num;

}  // namespace calbench::markerapp
