// cal-marker solve: theta and t from measured ridge positions (eqs. 9-10),
// with the nominal shape or with a marker-shape calibration document
// corrected at a location (eq. 38).
#pragma once

#include <Eigen/Core>

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/marker/pose_solve.h"
#include "libcal/marker/shape_calibration.h"

namespace calbench::markerapp {

// Bad measurements or a bad --location; what() names the input.
class MeasurementError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// "x,z,phi": x and z in mm, phi in degrees (the paper's pitches 30, 45,
// 60 deg). Throws MeasurementError naming the text.
MarkerLocation ParseLocation(const std::string& text);

// Ridge positions, one measurement a line: n numbers (mm) separated by
// commas (or blanks); blank lines and lines starting with '#' are skipped,
// and a first line that is not numbers is a header. Throws
// MeasurementError naming source and the line for a wrong count or a
// value that is not a finite number, and for a file without measurements.
std::vector<Eigen::VectorXd> ParseMeasurementCsv(const std::string& text, const std::string& source, int ridges);
std::vector<Eigen::VectorXd> ReadMeasurementCsv(const std::string& path, int ridges);

// Which correction a calibration applies: method 1 (the corrected shape is
// solved) or method 2 (the nominal solve's errors are subtracted).
enum class CorrectionMethod { kShape = 1, kErrorCurves = 2 };

// Solves measurements with one shape, or a calibration at one location.
class MarkerSolver {
 public:
  // Nominal: solves with shape. Throws MarkerDesignError when it breaks uniqueness.
  explicit MarkerSolver(const MarkerShape& shape);
  // Corrected at `where` by `method`.
  MarkerSolver(const ShapeCalibration& calibration, const MarkerLocation& where, CorrectionMethod method);

  PoseSolution Solve(const Eigen::VectorXd& l) const;
  int ridges() const { return solver_->shape().ridges(); }
  const MarkerShape& shape() const { return solver_->shape(); }

 private:
  std::unique_ptr<PoseSolver> solver_;
  const ShapeCalibration* calibration_ = nullptr;  // method 2 only
  MarkerLocation where_;
};

// One line for a person, and the CSV header and row (--input).
std::string SolutionLine(const PoseSolution& s, double q);
std::string SolutionCsvHeader();
std::string SolutionCsvRow(const PoseSolution& s, double q);

}  // namespace calbench::markerapp
