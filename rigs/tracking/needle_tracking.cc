#include "rigs/tracking/needle_tracking.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace calbench::track_needle {

namespace {

NeedleMarkings MarkingsFor(const TrackOptions& o, size_t num_points) {
  if (o.markings.spacings_mm.size() + 1 >= num_points && !o.markings.spacings_mm.empty()) {
    NeedleMarkings m = o.markings;
    m.spacings_mm.resize(num_points > 0 ? num_points - 1 : 0);
    return m;
  }
  return NeedleMarkings::Equal(static_cast<int>(num_points), o.spacing_mm, o.markings.tip_to_first_edge_mm);
}

nlohmann::json Vec(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

nlohmann::json LineJson(const NeedleLine& l) { return {{"point", Vec(l.point)}, {"direction", Vec(l.direction)}}; }

std::string Num(double v) {
  std::ostringstream s;
  s << std::setprecision(10) << v;
  return s.str();
}

std::string CsvCells(const std::optional<Eigen::VectorXd>& v, int n) {
  std::string out;
  for (int i = 0; i < n; ++i) out += "," + (v ? Num((*v)[i]) : std::string());
  return out;
}

std::string Quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// The edge whose measured half width is farthest outside the allowed ratio
// to the pose's prediction; nullopt if all agree (or none was measured).
struct WidthMismatch {
  std::size_t index = 0;
  double measured_px = 0, predicted_px = 0;
};
std::optional<WidthMismatch> WorstWidth(const std::vector<NeedleEdgePoint>& edges, const NeedlePose& axis_pose,
                                        const LensModel& lens, const TrackOptions& o) {
  std::optional<WidthMismatch> worst;
  double worst_excess = 0;
  for (std::size_t i = 0; i < edges.size() && i < axis_pose.points_camera.size(); ++i) {
    if (edges[i].half_width_px <= 0) continue;
    const double want = NeedleHalfWidthPx(lens, axis_pose.points_camera[i], axis_pose.direction_camera, o.needle_radius_mm);
    const double ratio = edges[i].half_width_px / want;
    const double excess = std::max(o.min_width_ratio / ratio, ratio / o.max_width_ratio);
    if (excess > 1 && excess > worst_excess) worst_excess = excess, worst = WidthMismatch{i, edges[i].half_width_px, want};
  }
  return worst;
}

}  // namespace

FrameResult TrackPoints(const std::string& frame, const std::vector<Eigen::Vector2d>& points,
                        const TrackerCalibration& calibration, const TrackOptions& options) {
  FrameResult r;
  r.frame = frame;
  r.edge_points_px = points;
  try {
    const NeedleMarkings m = MarkingsFor(options, points.size());
    r.pose = SolveNeedlePose(calibration.lens, points, m);
    if (options.refine) r.pose = RefineNeedlePose(calibration.lens, points, m, r.pose, options.refinement);
    r.pose = NeedleAxisFromNearGenerator(r.pose, options.needle_radius_mm);
  } catch (const NeedlePoseError& e) {
    r.reason = e.what();
    return r;
  }
  r.found = true;
  r.camera = r.pose.Line();
  r.transducer = r.camera.Transformed(calibration.T_transducer_camera);
  if (calibration.ultrasound) {
    const UltrasoundImageCalibration& us = *calibration.ultrasound;
    r.image = r.transducer.Transformed(us.T_transducer_image.inverse());
    r.intersection_mm = r.image->IntersectZPlane();
    if (r.intersection_mm) {
      r.intersection_px = Eigen::Vector2d(r.intersection_mm->x() / us.spacing_u_mm, r.intersection_mm->y() / us.spacing_v_mm);
    }
  }
  return r;
}

FrameResult TrackExtraction(const std::string& frame, const NeedleExtraction& extraction,
                            const TrackerCalibration& calibration, const TrackOptions& options) {
  if (!extraction.found) {
    FrameResult r;
    r.frame = frame;
    r.reason = "no needle: " + extraction.no_needle_reason;
    return r;
  }
  std::vector<NeedleEdgePoint> edges = extraction.edges;
  while (true) {
    std::vector<Eigen::Vector2d> points;
    for (const NeedleEdgePoint& e : edges) points.push_back(e.pixel);
    FrameResult r = TrackPoints(frame, points, calibration, options);
    r.centreline = extraction.centreline;
    r.tip_side_uncertain = r.found && extraction.diagnostics.tip_side_ambiguous;
    if (!r.found || options.min_width_ratio <= 0) return r;
    const std::optional<WidthMismatch> bad = WorstWidth(edges, r.pose, calibration.lens, options);
    if (!bad) return r;
    // A stray point beyond either end of the markings' run: the others may
    // still be the needle's.
    if (edges.size() > 3 && (bad->index == 0 || bad->index + 1 == edges.size())) {
      edges.erase(edges.begin() + std::ptrdiff_t(bad->index));
      continue;
    }
    std::ostringstream m;
    m << std::fixed << std::setprecision(1) << kTooFewEdges << ": the edge point at (" << edges[bad->index].pixel.x()
      << ", " << edges[bad->index].pixel.y() << ") shows the needle " << 2 * bad->measured_px
      << " px wide, but at the depth its points give ("
      << r.pose.points_camera[bad->index].z() << " mm) a " << 2 * options.needle_radius_mm << " mm needle is "
      << 2 * bad->predicted_px << " px wide: the " << edges.size()
      << " points found are not all marking edges of one needle (clutter, or another diameter: --needle-diameter)";
    FrameResult refused;
    refused.frame = frame;
    refused.reason = m.str();
    refused.edge_points_px = points;
    refused.centreline = extraction.centreline;
    return refused;
  }
}

std::vector<std::pair<std::string, std::vector<Eigen::Vector2d>>> ReadPointsCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot be read");
  std::vector<std::pair<std::string, std::vector<Eigen::Vector2d>>> frames;
  const std::string default_name = std::filesystem::path(path).stem().string();
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream s(line);
    for (std::string c; std::getline(s, c, ',');) cells.push_back(c);
    if (cells.size() != 2 && cells.size() != 3) {
      throw std::runtime_error(path + ":" + std::to_string(number) + ": expected \"frame,u,v\" or \"u,v\", got \"" +
                               line + "\"");
    }
    const std::string name = cells.size() == 3 ? cells[0] : default_name;
    double u = 0, v = 0;
    try {
      u = std::stod(cells[cells.size() - 2]);
      v = std::stod(cells.back());
    } catch (const std::exception&) {
      if (number == 1) continue;  // the header
      throw std::runtime_error(path + ":" + std::to_string(number) + ": \"" + line + "\" has no pixel numbers");
    }
    if (frames.empty() || frames.back().first != name) frames.push_back({name, {}});
    frames.back().second.push_back({u, v});
  }
  if (frames.empty()) throw std::runtime_error(path + ": no edge points");
  return frames;
}

LogFormat LogFormatFor(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".csv") return LogFormat::kCsv;
  if (ext == ".jsonl" || ext == ".json" || ext == ".ndjson") return LogFormat::kJsonLines;
  throw std::invalid_argument(path + ": log format unknown; name it .csv or .jsonl");
}

void WriteLogHeader(std::ostream& out, LogFormat format) {
  if (format != LogFormat::kCsv) return;
  out << "frame,found,edge_points,reprojection_rms_px,"
         "camera_px,camera_py,camera_pz,camera_dx,camera_dy,camera_dz,tip_camera_x,tip_camera_y,tip_camera_z,"
         "transducer_px,transducer_py,transducer_pz,transducer_dx,transducer_dy,transducer_dz,"
         "image_px,image_py,image_pz,image_dx,image_dy,image_dz,"
         "intersection_x_mm,intersection_y_mm,intersection_z_mm,intersection_u_px,intersection_v_px,reason\n";
}

void WriteLogLine(std::ostream& out, LogFormat format, const FrameResult& r) {
  if (format == LogFormat::kJsonLines) {
    nlohmann::json j = {{"frame", r.frame}, {"found", r.found}};
    nlohmann::json pts = nlohmann::json::array();
    for (const Eigen::Vector2d& q : r.edge_points_px) pts.push_back(Vec(q));
    j["edge_points_px"] = pts;
    if (!r.found) {
      j["reason"] = r.reason;
    } else {
      j["reprojection_rms_px"] = r.pose.reprojection_rms_px;
      j["refined"] = r.pose.refined;
      j["camera"] = LineJson(r.camera);
      j["tip_camera"] = Vec(r.pose.tip_camera);
      if (r.pose.covariance) {
        nlohmann::json rows = nlohmann::json::array();
        for (int i = 0; i < 6; ++i) rows.push_back(Vec(r.pose.covariance->row(i).transpose()));
        j["covariance_P1_U_camera"] = rows;  // 6 x 6, [P_1 (mm); U], from --edge-sigma
      }
      j["transducer"] = LineJson(r.transducer);
      if (r.image) j["ultrasound_image"] = LineJson(*r.image);
      if (r.intersection_mm) j["intersection_mm"] = Vec(*r.intersection_mm);
      if (r.intersection_px) j["intersection_px"] = Vec(*r.intersection_px);
      if (r.tip_side_uncertain) j["warning"] = kTipSideUncertain;
    }
    out << j.dump() << "\n" << std::flush;
    return;
  }
  out << Quoted(r.frame) << "," << (r.found ? 1 : 0) << "," << r.edge_points_px.size() << ","
      << (r.found ? Num(r.pose.reprojection_rms_px) : "");
  auto line6 = [&](const std::optional<NeedleLine>& l) {
    std::optional<Eigen::VectorXd> v;
    if (l) {
      v = Eigen::VectorXd(6);
      *v << l->point, l->direction;
    }
    return CsvCells(v, 6);
  };
  auto opt = [&](bool have, const Eigen::VectorXd& v) { return have ? std::optional<Eigen::VectorXd>(v) : std::nullopt; };
  out << line6(r.found ? std::optional<NeedleLine>(r.camera) : std::nullopt)
      << CsvCells(opt(r.found, r.pose.tip_camera), 3)
      << line6(r.found ? std::optional<NeedleLine>(r.transducer) : std::nullopt) << line6(r.image)
      << CsvCells(opt(r.intersection_mm.has_value(), r.intersection_mm.value_or(Eigen::Vector3d::Zero())), 3)
      << CsvCells(opt(r.intersection_px.has_value(), r.intersection_px.value_or(Eigen::Vector2d::Zero())), 2) << ","
      << Quoted(r.reason) << "\n"
      << std::flush;
}

std::string Summary(const FrameResult& r) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(2) << r.frame << ": ";
  if (!r.found) return s.str() + r.reason;
  const Eigen::IOFormat f(2, Eigen::DontAlignCols, " ", " ", "", "", "(", ")");
  s << r.edge_points_px.size() << " edges, camera P " << r.camera.point.format(f) << " mm dir "
    << r.camera.direction.format(Eigen::IOFormat(4, Eigen::DontAlignCols, " ", " ", "", "", "(", ")"))
    << ", transducer P " << r.transducer.point.format(f) << " mm";
  if (r.intersection_mm) {
    s << ", meets the ultrasound image at " << r.intersection_mm->head<2>().format(f) << " mm";
    if (r.intersection_px) s << " = pixel " << r.intersection_px->format(f);
  } else if (r.image) {
    s << ", parallel to the ultrasound image plane";
  }
  s << " (reprojection " << r.pose.reprojection_rms_px << " px" << (r.pose.refined ? ", refined" : "") << ")";
  if (r.tip_side_uncertain) s << "; " << kTipSideUncertain;
  return s.str();
}

}  // namespace calbench::track_needle
