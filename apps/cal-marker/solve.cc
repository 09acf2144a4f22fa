#include "apps/cal-marker/solve.h"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>

#include "apps/cal-marker/analyze.h"
#include "libcal/io/document_error.h"

namespace calbench::markerapp {
namespace {

constexpr double kDeg = std::numbers::pi / 180;
// No measurement file of this tool comes near it; a larger file is not one.
constexpr std::uintmax_t kMaxCsvBytes = 256u << 20;

// The fields of one line, split at commas, semicolons and blanks.
std::vector<std::string> Fields(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  for (char c : line) {
    if (c == ',' || c == ';' || c == ' ' || c == '\t' || c == '\r') {
      if (!field.empty()) out.push_back(field);
      field.clear();
    } else {
      field += c;
    }
  }
  if (!field.empty()) out.push_back(field);
  return out;
}

// The whole field as a finite number, or nullopt.
std::optional<double> ParseNumber(const std::string& field) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(field, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (used != field.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace

MarkerLocation ParseLocation(const std::string& text) {
  std::vector<std::string> parts;
  std::stringstream in(text);
  for (std::string p; std::getline(in, p, ',');) parts.push_back(p);
  std::vector<double> v;
  for (const std::string& p : parts)
    if (const auto x = ParseNumber(p)) v.push_back(*x);
  if (parts.size() != 3 || v.size() != 3)
    throw MeasurementError("--location '" + text + "': expected x,z,phi (x and z in mm, the pitch phi in degrees), "
                           "e.g. --location 0,50,45");
  if (std::abs(v[2]) > 180) throw MeasurementError("--location '" + text + "': the pitch phi is in degrees, -180 .. 180");
  return {v[0], v[1], v[2] * kDeg};
}

std::vector<Eigen::VectorXd> ParseMeasurementCsv(const std::string& text, const std::string& source, int ridges) {
  std::vector<Eigen::VectorXd> out;
  std::stringstream in(text);
  int number = 0;
  bool first = true;
  for (std::string line; std::getline(in, line);) {
    ++number;
    const std::vector<std::string> fields = Fields(line);
    if (fields.empty() || fields.front().starts_with("#")) continue;
    Eigen::VectorXd l(ridges);
    bool numeric = true;
    for (std::size_t i = 0; i < fields.size() && numeric; ++i) {
      const auto v = ParseNumber(fields[i]);
      numeric = v.has_value();
      if (numeric && int(i) < ridges) l(Eigen::Index(i)) = *v;
    }
    const bool header = first && !numeric;
    first = false;
    if (header) continue;
    const std::string where = source + ": line " + std::to_string(number) + ": ";
    if (!numeric) throw MeasurementError(where + "'" + line + "' is not a row of ridge positions in mm (numbers)");
    if (int(fields.size()) != ridges)
      throw MeasurementError(where + std::to_string(fields.size()) + " values, but the shape has " +
                             std::to_string(ridges) + " ridges (one position in mm per ridge)");
    out.push_back(l);
  }
  if (out.empty()) throw MeasurementError(source + ": no measurements (one row of " + std::to_string(ridges) +
                                          " ridge positions in mm per line)");
  return out;
}

std::vector<Eigen::VectorXd> ReadMeasurementCsv(const std::string& path, int ridges) {
  std::string text;
  try {
    text = ReadBoundedFile(path, kMaxCsvBytes, "larger than 256 MiB: not a measurement file");
  } catch (const DocumentError& e) {
    throw MeasurementError(e.what());
  }
  return ParseMeasurementCsv(text, path, ridges);
}

MarkerSolver::MarkerSolver(const MarkerShape& shape) : solver_(std::make_unique<PoseSolver>(shape)) {}

MarkerSolver::MarkerSolver(const ShapeCalibration& calibration, const MarkerLocation& where, CorrectionMethod method)
    : where_(where) {
  if (method == CorrectionMethod::kShape) {
    solver_ = std::make_unique<PoseSolver>(calibration.CorrectedShape(where));
  } else {
    solver_ = std::make_unique<PoseSolver>(calibration.nominal());
    calibration_ = &calibration;
  }
}

PoseSolution MarkerSolver::Solve(const Eigen::VectorXd& l) const {
  const PoseSolution s = solver_->Solve(l);
  return calibration_ ? calibration_->CorrectPose(s, where_) : s;
}

std::string SolutionLine(const PoseSolution& s, double q) {
  std::string line = "theta " + Num(s.theta, 6) + " rad (" + Num(s.theta / kDeg, 3) + " deg)" +
                     (s.at_jump ? " at a jump" : "") + ", t " + Num(s.t, 4) + " mm, residual " + Num(s.residual, 4) +
                     " mm";
  if (std::isinf(s.second_residual)) return line + "; no second minimum";
  line += "; second minimum theta " + Num(s.second_theta, 6) + " rad, t " + Num(s.second_t, 4) + " mm, residual " +
          Num(s.second_residual, 4) + " mm (gap " + Num(s.second_residual - s.residual, 4) + " mm)";
  if (s.Ambiguous(q)) line += "  AMBIGUOUS: the gap is below q = " + Num(q, 3) + " mm, theta is not identified";
  return line;
}

std::string SolutionCsvHeader() {
  return "theta_rad,t_mm,residual_mm,second_theta_rad,second_t_mm,second_residual_mm,ambiguous,at_jump";
}

std::string SolutionCsvRow(const PoseSolution& s, double q) {
  char b[256];
  std::snprintf(b, sizeof b, "%.9f,%.9f,%.9g,%.9f,%.9f,%.9g,%d,%d", s.theta, s.t, s.residual, s.second_theta,
                s.second_t, s.second_residual, s.Ambiguous(q) ? 1 : 0, s.at_jump ? 1 : 0);
  return b;
}

}  // namespace calbench::markerapp
