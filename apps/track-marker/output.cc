#include "apps/track-marker/output.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

namespace calbench::trackmarker {
namespace {

using nlohmann::json;

json Matrix(const RigidTransform& T) {
  const Eigen::Matrix4d M = T.matrix();
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
  return rows;
}

json Number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json Row(const TrackedVolume& v, const std::optional<VolumeTruthRow>& truth) {
  json row = {{"index", v.index},
              {"source", v.source},
              {"time_s", v.time_s},
              {"status", ToString(v.status)},
              {"filter", ToString(v.filter)},
              {"lost", v.lost()},
              {"tentative", v.tentative},
              {"detail", v.detail},
              {"mahalanobis2", Number(v.mahalanobis2)}};
  if (v.T_im_M && v.pose) {
    const PoseVector& p = *v.pose;
    row["T_im_M"] = Matrix(*v.T_im_M);
    row["position_mm"] = {p(kPoseX), p(kPoseY), p(kPoseZ)};
    row["phi_rad"] = p(kPosePhi);
    row["psi_rad"] = p(kPosePsi);
    row["theta_rad"] = v.theta;
    row["t_mm"] = v.t;
  } else {
    for (const char* key : {"T_im_M", "position_mm", "phi_rad", "psi_rad", "theta_rad", "t_mm"}) row[key] = nullptr;
  }
  if (v.measured) {
    const MarkerMeasurement& m = *v.measured;
    row["measured"] = {{"theta_rad", m.solve.theta},
                       {"t_mm", m.solve.t},
                       {"l_mm", std::vector<double>(m.l.data(), m.l.data() + m.l.size())},
                       {"residual_mm", m.solve.residual},
                       {"ambiguous", m.ambiguous},
                       {"T_im_M", Matrix(m.T_im_M)}};
  } else {
    row["measured"] = nullptr;
  }
  if (truth)
    row["truth"] = {{"T_im_M", Matrix(truth->T_im_M)},
                    {"theta_rad", truth->theta},
                    {"t_mm", truth->t},
                    {"marker_in_view", truth->marker_in_view}};
  return row;
}

std::string Cell(double v) {
  if (!std::isfinite(v)) return "";
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

// RFC 4180: a field with a comma, quote or newline is quoted, quotes doubled.
std::string Quoted(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

void AppendTransform(std::ostringstream& s, const std::optional<RigidTransform>& T) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) s << ',' << (T ? Cell(T->matrix()(r, c)) : "");
}

std::string Csv(const std::vector<TrackedVolume>& volumes, const std::vector<std::optional<VolumeTruthRow>>& truth) {
  std::ostringstream s;
  s << "index,source,time_s,status,filter,lost,tentative,x_mm,y_mm,z_mm,phi_rad,psi_rad,theta_rad,t_mm";
  for (const char* prefix : {"", "measured_", "truth_"})
    for (const char* e : {"r00", "r01", "r02", "tx", "r10", "r11", "r12", "ty", "r20", "r21", "r22", "tz"})
      s << ',' << prefix << e;
  s << ",measured_theta_rad,measured_t_mm,residual_mm,mahalanobis2,truth_theta_rad,truth_t_mm,detail\n";
  for (std::size_t k = 0; k < volumes.size(); ++k) {
    const TrackedVolume& v = volumes[k];
    const std::optional<VolumeTruthRow>& t = k < truth.size() ? truth[k] : std::nullopt;
    s << v.index << ',' << Quoted(v.source) << ',' << Cell(v.time_s) << ',' << ToString(v.status) << ','
      << ToString(v.filter) << ',' << (v.lost() ? "true" : "false") << ',' << (v.tentative ? "true" : "false");
    const bool posed = v.T_im_M && v.pose;
    for (int i = 0; i < 5; ++i) s << ',' << (posed ? Cell((*v.pose)(i)) : "");
    s << ',' << (posed ? Cell(v.theta) : "") << ',' << (posed ? Cell(v.t) : "");
    AppendTransform(s, posed ? v.T_im_M : std::nullopt);
    AppendTransform(s, v.measured ? std::optional<RigidTransform>(v.measured->T_im_M) : std::nullopt);
    AppendTransform(s, t ? std::optional<RigidTransform>(t->T_im_M) : std::nullopt);
    s << ',' << (v.measured ? Cell(v.measured->solve.theta) : "") << ',' << (v.measured ? Cell(v.measured->solve.t) : "")
      << ',' << (v.measured ? Cell(v.measured->solve.residual) : "") << ',' << Cell(v.mahalanobis2) << ','
      << (t ? Cell(t->theta) : "") << ',' << (t ? Cell(t->t) : "") << ',' << Quoted(v.detail) << '\n';
  }
  return s.str();
}

}  // namespace

OutputFormat FormatOf(const std::string& path) {
  return std::filesystem::path(path).extension() == ".csv" ? OutputFormat::kCsv : OutputFormat::kJsonLines;
}

std::string FormatTrack(const std::vector<TrackedVolume>& volumes,
                        const std::vector<std::optional<VolumeTruthRow>>& truth, OutputFormat format) {
  if (format == OutputFormat::kCsv) return Csv(volumes, truth);
  std::string out;
  for (std::size_t k = 0; k < volumes.size(); ++k)
    out += Row(volumes[k], k < truth.size() ? truth[k] : std::nullopt).dump() + "\n";
  return out;
}

}  // namespace calbench::trackmarker
