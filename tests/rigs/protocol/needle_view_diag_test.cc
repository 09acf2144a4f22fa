// Why a needle frame of the simulated accuracy benches is or is not
// tracked (issue 15): the twin's truth of each grid hole's and each
// stage-steps point's needle view (the marking edges inside the imager,
// their image gaps, the needle's angle to the viewing ray, the band
// contrast in the rendered frame) beside what the tracker found, each frame
// classified as
//   bench       fewer than 4 marking edges from the tip's first one in view,
//               gaps below the extraction's peak distance, the needle seen
//               nearly end-on, or bands too faint: the bench's design;
//   extraction  the edges are in view and well imaged but the tracker
//               finds no needle (or fewer edges): the extraction's;
//   assignment  the tracker's edges are true edges but numbered from the
//               wrong one (the tip a whole number of spacings off).
// Each rendered frame is also extracted with the true centreline given as
// the previous frame's line: found then, the initial line (Hough / wide
// search) or the tip rule was the failure; not found, a later stage.
// The first tests check the shipped benches' geometry (no rendering); the
// rendered ones track a few frames cheaply (all, as the session rendered
// them, with CALBENCH_NEEDLE_DIAG_FULL) and print the table. Set CALBENCH_NEEDLE_DIAG_FRAMES to a folder to get every
// failing frame as PNG (raw, and annotated: true edges white ticks, the
// extraction's cluster centres black squares).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <map>
#include <numbers>
#include <optional>
#include <sstream>

#include "libcal/camera/opencv_api.h"
#include "libcal/io/json_geometry.h"
#include "rigs/motion/noise.h"
#include "rigs/protocol/grid_protocol.h"
#include "rigs/protocol/needle_bench.h"
#include "tests/rigs/protocol/needle_test_bench.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
constexpr double kDeg = std::numbers::pi / 180;

// One needle pose of a bench protocol: where the twin puts the tip, the
// needle's direction (tip to hub), camera frame, and the protocol step the
// frame is keyed to.
struct NeedleShot {
  std::string name;
  Eigen::Vector3d tip, direction;
  std::uint64_t step = 0;
  std::vector<Eigen::Vector3d> other_holes;  // grid: the plate's other holes (camera frame), dark dots beside the needle
};

json ReadBench(const std::string& name) { return testing::ShippedBenchJson(name); }

// The grid protocol's poses (grid_protocol.cc): hole i is acquired at
// step 6 + 5 i with the operator's placement error keyed to that step.
std::vector<NeedleShot> GridShots(const json& bench) {
  const json& g = bench.at("grid");
  const GridDevice device =
      LoadGridDevice(fs::path(CALBENCH_FIXTURES_DIR) / "devices" / (g.at("device").get<std::string>() + ".json"));
  const RigidTransform T_camera_plate = ReadRotationVectorPose(JsonNode(g.at("T_camera_plate"), "grid"));
  const double angle = g.at("needle_angle_deg").get<double>() * kDeg;
  const double azimuth = g.at("needle_azimuth_deg").get<double>() * kDeg;
  const Eigen::Vector3d direction =
      NeedleThrough(Eigen::Vector3d(0, 0, 1), std::numbers::pi - angle, std::numbers::pi + azimuth, 0).direction_camera;
  const json& a = g.at("acquisition");
  const double sigma = a.at("placement_sigma_mm").get<double>();
  const std::uint64_t seed = a.at("placement_seed").get<std::uint64_t>();
  std::vector<NeedleShot> shots;
  for (int r = 0; r < device.layout.rows; ++r) {
    for (int c = 0; c < device.layout.cols; ++c) {
      const std::uint64_t k = 6 + 5 * std::uint64_t(shots.size());
      const Eigen::Vector3d off(sigma * HashGaussian(seed, 1, k), sigma * HashGaussian(seed, 2, k), 0);
      shots.push_back({"hole (" + std::to_string(r) + ", " + std::to_string(c) + ")",
                       T_camera_plate * (device.layout.hole(r, c) + off), direction, k, {}});
      for (int r2 = 0; r2 < device.layout.rows; ++r2)
        for (int c2 = 0; c2 < device.layout.cols; ++c2)
          if (r2 != r || c2 != c) shots.back().other_holes.push_back(T_camera_plate * device.layout.hole(r2, c2));
    }
  }
  return shots;
}

// The stage-steps protocol's poses: the needle translated by the stages
// from its reference pose (transducer frame), seen by the mounted camera.
std::vector<NeedleShot> StageStepsShots(const json& bench, const RigidTransform& T_transducer_camera) {
  const json& s = bench.at("stage_steps");
  const auto vec = [](const json& v) { return Eigen::Vector3d(v[0].get<double>(), v[1].get<double>(), v[2].get<double>()); };
  const RigidTransform T_camera_transducer = T_transducer_camera.inverse();
  const json& a = s.at("acquisition");
  std::vector<NeedleShot> shots;
  std::uint64_t series = 0;
  for (const json& depth : a.at("depths")) {
    for (int i = 0; i < a.at("lateral_positions").get<int>(); ++i) {
      const double lateral = a.at("lateral_first").get<double>() + i * a.at("lateral_step_mm").get<double>();
      const Eigen::Vector3d tip =
          vec(s.at("needle").at("tip")) +
          (lateral - s.at("reference_positions").at("lateral").get<double>()) * vec(s.at("lateral_direction")) +
          (depth.get<double>() - s.at("reference_positions").at("depth").get<double>()) * vec(s.at("depth_direction"));
      std::ostringstream name;
      name << "point " << shots.size() + 1 << " (lateral " << lateral << ", depth " << depth.get<double>() << ")";
      shots.push_back({name.str(), T_camera_transducer * tip,
                       T_camera_transducer.rotation() * vec(s.at("needle").at("direction")).normalized(),
                       5 + 4 * std::uint64_t(shots.size()) + series, {}});  // the protocol's steps
    }
    ++series;
  }
  return shots;
}

// ---------------------------------------------------------------- the truth

struct EdgeTruth {
  double axial_mm = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // Q_i
  bool visible = false;
  double gap_px = 0;       // to the next edge hubwards (0 for the last)
  double contrast = 0;     // grey step across it in the frame (rendered only)
  double half_width_px = 0;
};

struct ViewTruth {
  std::vector<EdgeTruth> edges;  // every band edge, from the tip
  // The run of consecutive visible edges the frame's pose rests on: from
  // the first edge when the tip is measured (grid, pivot: the tip is
  // numbered from it), else the longest (stage-steps: the line only).
  int run_first = 0, run_count = 0;
  double min_gap_px = 0;     // within that run
  // Of that run, the longest stretch whose gaps are all at least the
  // extraction's peak distance (from the run's tip end when the tip is
  // measured): the edges it can resolve.
  int resolvable = 0, resolvable_first = 0;
  double ray_angle_deg = 0;  // needle to the viewing ray of the marked part
};

ViewTruth TrueView(const TrueNeedleView& view, const LensModel& lens, double radius_mm, bool from_tip,
                   double peak_distance_px) {
  ViewTruth t;
  for (const NeedleEdgeView& e : view.edges) {
    EdgeTruth et;
    et.axial_mm = e.axial_mm;
    et.pixel = e.centreline_pixel;
    et.visible = e.visible;
    const Eigen::Vector3d side = view.axis.direction.cross(e.axis_point_camera).normalized();
    et.half_width_px = (lens.Project(e.axis_point_camera + radius_mm * side) - e.axis_pixel).norm();
    t.edges.push_back(et);
  }
  for (std::size_t i = 0; i + 1 < t.edges.size(); ++i) t.edges[i].gap_px = (t.edges[i + 1].pixel - t.edges[i].pixel).norm();
  for (int first = 0; first < int(t.edges.size()) && (first == 0 || !from_tip); ++first) {
    int n = 0;
    while (first + n < int(t.edges.size()) && t.edges[std::size_t(first + n)].visible) ++n;
    if (n > t.run_count) t.run_first = first, t.run_count = n;
  }
  t.min_gap_px = t.run_count < 2 ? 0 : 1e9;
  for (int i = t.run_first; i + 1 < t.run_first + t.run_count; ++i)
    t.min_gap_px = std::min(t.min_gap_px, t.edges[std::size_t(i)].gap_px);
  for (int first = t.run_first; first < t.run_first + t.run_count && (first == t.run_first || !from_tip); ++first) {
    int n = 1;
    while (first + n < t.run_first + t.run_count && t.edges[std::size_t(first + n - 1)].gap_px >= peak_distance_px) ++n;
    if (n > t.resolvable) t.resolvable = n, t.resolvable_first = first;
  }
  const Eigen::Vector3d middle = view.axis.point + 30 * view.axis.direction;
  t.ray_angle_deg = std::acos(std::min(1.0, std::abs(middle.normalized().dot(view.axis.direction)))) / kDeg;
  return t;
}

// The needle-sim / stage-steps camera in the twin, without rendering.
TrueNeedleView TrueNeedleOf(const NeedleCameraBench& camera, const NeedleShot& shot) {
  SimulatedCamera twin("diag", camera.true_lens, camera.render);
  Scene scene;
  scene.AddNeedle(camera.NeedleAt(shot.tip, shot.direction));
  twin.SetScene(scene);
  return twin.TrueNeedle(0);
}

// What the extraction needs of the view (its options: a peak distance, 4
// edges from the first): the bench's conditions for a trackable frame.
std::string BenchCause(const ViewTruth& t, const NeedleCameraBench& camera) {
  const NeedleExtractionOptions& x = camera.tracker.extraction;
  std::ostringstream why;
  const int needed = std::max(4, x.min_edge_points);
  if (t.ray_angle_deg < 20) why << "needle " << t.ray_angle_deg << " deg from the viewing ray (end-on); ";
  if (t.run_count < needed)
    why << t.run_count << " consecutive edges in view from edge " << t.run_first << ", " << needed << " needed; ";
  else if (t.resolvable < needed)
    why << "only " << t.resolvable << " consecutive edges in view at least the peak distance "
        << x.min_peak_distance_px << " px apart, " << needed << " needed; ";
  return why.str();
}

void ExpectEveryShotTrackableByDesign(const NeedleCameraBench& camera, const std::vector<NeedleShot>& shots,
                                      bool from_tip) {
  for (const NeedleShot& s : shots) {
    const ViewTruth t = TrueView(TrueNeedleOf(camera, s), camera.true_lens, camera.needle.radius_mm(), from_tip,
                                 camera.tracker.extraction.min_peak_distance_px);
    EXPECT_EQ(BenchCause(t, camera), "") << s.name << ": " << t.run_count << " edges in view from edge "
                                         << t.run_first << ", " << t.resolvable << " resolvable, gaps >= "
                                         << t.min_gap_px << " px, " << t.ray_angle_deg << " deg to the ray";
  }
}

// The shipped benches' geometry: every hole and every point shows the
// tip's first marking edge and at least 4 consecutive edges after it inside
// the imager, no closer together than the extraction's peak distance (the
// paper's minpeakdistance: two edges closer than it cannot both be peaks),
// the needle well off the viewing ray. A failing hole or point is the
// bench's fault, not the tracker's.
TEST(NeedleViewDiag, GridHolesShowFourMarkingEdgesFromTheTip) {
  const json bench = ReadBench("needle-sim");
  const NeedleCameraBench camera = ReadNeedleCameraBench(bench, "needle-sim.json");
  const std::vector<NeedleShot> shots = GridShots(bench);
  // The paper's grid test: the needle 59.0 deg (mean) to the grid plane
  // and 19.6 deg to the image plane.
  const Eigen::Vector3d normal =
      ReadRotationVectorPose(JsonNode(bench.at("grid").at("T_camera_plate"), "grid")).rotation().col(2);
  std::cout << "needle to the grid plane " << std::asin(std::abs(shots[0].direction.dot(normal))) / kDeg
            << " deg, to the image plane " << std::asin(std::abs(shots[0].direction.z())) / kDeg << " deg\n";
  ExpectEveryShotTrackableByDesign(camera, shots, true);
}

TEST(NeedleViewDiag, StageStepsPointsShowFourMarkingEdgesFromTheTip) {
  const json bench = ReadBench("stage-steps-sim");
  const NeedleCameraBench camera = ReadNeedleCameraBench(bench, "stage-steps-sim.json");
  ExpectEveryShotTrackableByDesign(camera, StageStepsShots(bench, camera.T_transducer_camera), false);
}

// The classifier names a bench cause when there is one: the needle turned
// towards the optical axis (10 deg: seen nearly end-on, its markings
// crowded), and the plate moved out of view (no edge in the imager).
TEST(NeedleViewDiag, BenchCausesAreNamed) {
  json bench = ReadBench("needle-sim");
  const NeedleCameraBench camera = ReadNeedleCameraBench(bench, "needle-sim.json");
  json end_on = bench;
  end_on["grid"]["needle_angle_deg"] = 10;
  for (const NeedleShot& s : GridShots(end_on)) {
    const ViewTruth t = TrueView(TrueNeedleOf(camera, s), camera.true_lens, camera.needle.radius_mm(), true,
                                 camera.tracker.extraction.min_peak_distance_px);
    EXPECT_NE(BenchCause(t, camera).find("end-on"), std::string::npos) << s.name << ": " << BenchCause(t, camera);
  }
  json aside = bench;
  aside["grid"]["T_camera_plate"]["translation"][0] = 150;
  for (const NeedleShot& s : GridShots(aside)) {
    const ViewTruth t = TrueView(TrueNeedleOf(camera, s), camera.true_lens, camera.needle.radius_mm(), true,
                                 camera.tracker.extraction.min_peak_distance_px);
    EXPECT_NE(BenchCause(t, camera).find("0 consecutive edges in view"), std::string::npos)
        << s.name << ": " << BenchCause(t, camera);
  }
}

// ---------------------------------------------------------------- rendered

double PatchMean(const ImageU8& im, const Eigen::Vector2d& q) {
  double s = 0;
  int n = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int x = int(std::lround(q.x())) + dx, y = int(std::lround(q.y())) + dy;
      if (x < 0 || y < 0 || x >= im.width || y >= im.height) continue;
      s += im.pixels[std::size_t(y) * std::size_t(im.width) + std::size_t(x)];
      ++n;
    }
  return n ? s / n : 0;
}

void Mark(ImageU8* im, const Eigen::Vector2d& q, int half, std::uint8_t grey) {
  for (int dy = -half; dy <= half; ++dy)
    for (int dx = -half; dx <= half; ++dx) {
      const int x = int(std::lround(q.x())) + dx, y = int(std::lround(q.y())) + dy;
      if (x >= 0 && y >= 0 && x < im->width && y < im->height)
        im->pixels[std::size_t(y) * std::size_t(im->width) + std::size_t(x)] = grey;
    }
}

struct Diagnosis {
  std::string cls;  // "tracked", "bench", "extraction", "assignment"
  std::string detail;
};

// Matches points to the true visible edges (nearest within 4 px): the
// index of each, -1 for none.
std::vector<int> MatchEdges(const ViewTruth& t, const std::vector<Eigen::Vector2d>& points) {
  std::vector<int> m;
  for (const Eigen::Vector2d& q : points) {
    int best = -1;
    double d_best = 4;
    for (std::size_t i = 0; i < t.edges.size(); ++i) {
      const double d = (t.edges[i].pixel - q).norm();
      if (t.edges[i].visible && d < d_best) best = int(i), d_best = d;
    }
    m.push_back(best);
  }
  return m;
}

std::string Indices(const std::vector<int>& v) {
  std::ostringstream s;
  for (std::size_t i = 0; i < v.size(); ++i) s << (i ? "," : "") << v[i];
  return s.str();
}

Diagnosis Diagnose(const ViewTruth& t, const NeedleCameraBench& camera, const track_needle::FrameResult& tracked,
                   const NeedleExtraction& x, const NeedleShot& shot, bool from_tip,
                   const std::optional<NeedleExtraction>& with_true_line) {
  std::ostringstream d;
  const std::string bench_cause = BenchCause(t, camera);
  double min_contrast = 1e9;
  const int last = t.run_first + t.run_count - 1;
  double max_gap = 0;
  for (int i = t.run_first; i < last; ++i) max_gap = std::max(max_gap, t.edges[std::size_t(i)].gap_px);
  // The band contrast of the edges the extraction can resolve.
  for (int i = t.resolvable_first; i < t.resolvable_first + t.resolvable; ++i)
    min_contrast = std::min(min_contrast, t.edges[std::size_t(i)].contrast);
  d << t.run_count << " edges in view from edge " << t.run_first << " (gaps " << std::fixed << std::setprecision(0)
    << t.min_gap_px << ".." << max_gap << " px, half width "
    << std::setprecision(1) << (t.run_count ? t.edges[std::size_t(t.run_first)].half_width_px : 0)
    << " px, " << t.resolvable << " resolvable at the peak distance, contrast >= "
    << std::setprecision(0) << min_contrast << " grey), " << t.ray_angle_deg << " deg to the ray; ";
  const std::vector<int> clusters = MatchEdges(t, x.diagnostics.cluster_centres);
  double border = 1e9;  // the run's edges' distance to the imager's border
  const ImagerSize im = camera.true_lens.imager();
  for (int i = t.run_first; i <= last; ++i) {
    const Eigen::Vector2d& q = t.edges[std::size_t(i)].pixel;
    border = std::min({border, q.x(), q.y(), im.width - 1 - q.x(), im.height - 1 - q.y()});
  }
  d << "the edge nearest the imager's border " << std::setprecision(0) << border << " px from it; ";
  d << "extraction (" << x.diagnostics.initial_source << " line, " << x.diagnostics.lines_on_needle << "/"
    << x.diagnostics.lines_tried << " lines on the needle): " << (x.found ? "found" : x.no_needle_reason)
    << ", cluster centres on true edges [" << Indices(clusters) << "]";
  if (x.found) {
    std::vector<int> signs;
    for (const NeedleEdgePoint& e : x.edges) signs.push_back(e.to_black);
    std::ostringstream err;
    const std::vector<int> on = MatchEdges(t, x.Points());
    for (std::size_t i = 0; i < on.size(); ++i) {
      if (on[i] < 0) continue;
      const Eigen::Vector2d e = x.Points()[i] - t.edges[std::size_t(on[i])].pixel;
      const double along = e.dot(x.centreline.direction);
      err << (i ? " " : "") << std::setprecision(1) << along << "/" << std::sqrt(std::max(0.0, e.squaredNorm() - along * along));
    }
    d << ", its edges on true edges [" << Indices(on) << "] off by along/across [" << err.str() << "] px to_black ["
      << Indices(signs)
      << "] tip rule " << x.diagnostics.tip_rule << (x.diagnostics.tip_step_dropped ? " (tip step dropped)" : "");
  }
  if (tracked.found) {
    const std::vector<int> m = MatchEdges(t, tracked.edge_points_px);
    const double tip_error = (tracked.pose.tip_camera - shot.tip).norm();
    d << "; tracked edges on true edges [" << Indices(m) << "], tip " << std::setprecision(2) << tip_error
      << " mm from truth";
    // Every tracked edge a true one, none skipped (the spacings' scale),
    // in either order (the line does not depend on which end is the tip).
    const int step = m.size() > 1 && m[1] < m[0] ? -1 : 1;
    bool consecutive = true;
    for (std::size_t i = 0; i < m.size(); ++i) consecutive = consecutive && m[i] >= 0 && m[i] == m[0] + step * int(i);
    if (!consecutive || (from_tip && (tip_error > 5 || m[0] != 0))) {
      if (with_true_line && with_true_line->found)
        d << "; given the true line as the previous frame's: edges on true edges ["
          << Indices(MatchEdges(t, with_true_line->Points())) << "]";
      return {"assignment", d.str()};
    }
    return {"tracked", d.str()};
  }
  d << "; tracker: " << tracked.reason;
  if (!shot.other_holes.empty() && t.run_count >= 2) {
    // How close the other holes' dark dots come to the needle's image
    // (within its marked part in view): the random lines reach +-40 px.
    const Eigen::Vector2d a = t.edges[std::size_t(t.run_first)].pixel;
    const Eigen::Vector2d b = t.edges[std::size_t(t.run_first + t.run_count - 1)].pixel;
    double nearest = 1e9;
    int within_40 = 0;
    for (const Eigen::Vector3d& h : shot.other_holes) {
      const Eigen::Vector2d q = camera.true_lens.Project(h);
      const double f = std::clamp((q - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
      const double dist = (q - (a + f * (b - a))).norm();
      nearest = std::min(nearest, dist);
      within_40 += dist < 40;
    }
    d << "; other holes within 40 px of the needle's marked part: " << within_40 << " (nearest "
      << std::setprecision(0) << nearest << " px)";
  }
  if (with_true_line) {
    d << "; given the true line as the previous frame's: "
      << (with_true_line->found ? "found, edges on true edges [" + Indices(MatchEdges(t, with_true_line->Points())) + "]"
                                : with_true_line->no_needle_reason);
  }
  if (!x.found) {
    d << "; initial lines tried:";
    for (const std::string& a : x.diagnostics.attempts) d << " [" << a << "]";
  }
  if (!bench_cause.empty() || min_contrast < 15) return {"bench", bench_cause + d.str()};
  return {"extraction", d.str()};
}

// A fixture for the rendered table: the true calibration documents (the
// tracker's errors are then its own), cheap frames.
struct RenderedDiag {
  testing::TempDir dir;
  json bench;
  NeedleCameraBench camera;
  ChainCalibrations calibrations;

  // CALBENCH_NEEDLE_DIAG_FULL set: the shipped render (the session's
  // frames, to the noise), else the tests' cheap one.
  static bool Full() { return std::getenv("CALBENCH_NEEDLE_DIAG_FULL") != nullptr; }

  explicit RenderedDiag(json b) : bench(std::move(b)) {
    if (!Full()) {
      bench["needle_camera"]["render"]["samples_per_axis"] = 1;
      bench["needle_camera"]["render"]["ray_lattice_step_px"] = 4;
    }
    camera = ReadNeedleCameraBench(bench, "bench.json");
    calibrations = testing::WriteNeedleCalibrations(dir / "cal", camera.true_lens, camera.T_transducer_camera);
  }

  // The shots to render: all with the shipped render, else `cheap` (indices).
  static std::vector<NeedleShot> Pick(const std::vector<NeedleShot>& all, const std::vector<std::size_t>& cheap) {
    if (Full()) return all;
    std::vector<NeedleShot> picked;
    for (std::size_t i : cheap) picked.push_back(all.at(i));
    return picked;
  }

  std::map<std::string, int> Run(const std::vector<NeedleShot>& shots, const Scene& fixtures, bool from_tip) {
    const NeedleCameraTracker tracker(calibrations, camera.tracker);
    NeedleBenchCamera twin(camera);
    const char* out = std::getenv("CALBENCH_NEEDLE_DIAG_FRAMES");
    std::map<std::string, int> counts;
    for (const NeedleShot& s : shots) {
      const NeedleBenchCamera::Shot shot = twin.Render(fixtures, camera.NeedleAt(s.tip, s.direction), s.step);
      ViewTruth t = TrueView(*shot.needle, camera.true_lens, camera.needle.radius_mm(), from_tip,
                             camera.tracker.extraction.min_peak_distance_px);
      for (std::size_t i = 0; i < t.edges.size(); ++i) {
        const std::size_t j = std::min(i, t.edges.size() - 2);
        const Eigen::Vector2d along = (t.edges[j + 1].pixel - t.edges[j].pixel).normalized();
        t.edges[i].contrast = std::abs(PatchMean(shot.image, t.edges[i].pixel + 4 * along) -
                                       PatchMean(shot.image, t.edges[i].pixel - 4 * along));
      }
      // As the protocols: the grid's tracker refuses a first edge that is
      // not the tip's; stage-steps measures the line only.
      const NeedleExtraction x = ExtractNeedleFeatures(shot.image, tracker.settings().extraction);
      const track_needle::FrameResult tracked =
          from_tip ? tracker.Track(s.name, shot.image)
                   : track_needle::TrackExtraction(s.name, x, tracker.calibration(), tracker.settings().track);
      // The same frame with the true centreline as the previous frame's
      // line (tip to hub): tells a lost initial line (or tip rule) from a
      // failure further on.
      std::optional<NeedleExtraction> with_true_line;
      if (t.run_count >= 2) {
        const Eigen::Vector2d a = t.edges[std::size_t(t.run_first)].pixel;
        const Eigen::Vector2d b = t.edges[std::size_t(t.run_first + t.run_count - 1)].pixel;
        with_true_line = ExtractNeedleFeatures(shot.image, tracker.settings().extraction, ImageLine2{a, (b - a).normalized()});
      }
      const Diagnosis d = Diagnose(t, camera, tracked, x, s, from_tip, with_true_line);
      ++counts[d.cls];
      std::cout << s.name << ": " << d.cls << ": " << d.detail << "\n";
      if (out && d.cls != "tracked") {
        std::string stem = s.name;
        for (char& ch : stem)
          if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
        fs::create_directories(out);
        WriteImage((fs::path(out) / (stem + ".png")).string(), shot.image);
        ImageU8 marked = shot.image;
        for (const EdgeTruth& e : t.edges)
          if (e.visible) Mark(&marked, e.pixel, 3, 255);
        for (const Eigen::Vector2d& q : x.diagnostics.cluster_centres) Mark(&marked, q, 1, 0);
        WriteImage((fs::path(out) / (stem + "-marked.png")).string(), marked);
      }
    }
    return counts;
  }
};

// The plate under the grid's needle (as grid_protocol.cc's hole frames: the
// base's surface with the holes, at the holes' depth).
Scene GridPlate(const json& bench) {
  const json& g = bench.at("grid");
  const GridDevice d =
      LoadGridDevice(fs::path(CALBENCH_FIXTURES_DIR) / "devices" / (g.at("device").get<std::string>() + ".json"));
  ClutterPlane plate;
  plate.T_camera_plane = ReadRotationVectorPose(JsonNode(g.at("T_camera_plate"), "grid")) *
                         RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, d.layout.origin.z()));
  plate.rect = {d.outline[0], d.outline[1], d.outline[2], d.outline[3]};
  plate.base_albedo = d.plate_albedo;
  for (int r = 0; r < d.layout.rows; ++r)
    for (int c = 0; c < d.layout.cols; ++c) {
      ClutterShape hole;
      hole.centre = d.layout.hole(r, c).head<2>();
      hole.half_size = Eigen::Vector2d::Constant(d.hole_diameter_mm / 2);
      hole.albedo = d.hole_albedo;
      plate.shapes.push_back(hole);
    }
  Scene scene;
  scene.AddClutter(plate);
  return scene;
}

// Holes of the shipped grid rendered, tracked and classified: by default
// four (cheap render; in the session's frames they were a pose above the
// reprojection limit, a lost needle, a reversed numbering and a tracked
// hole), with CALBENCH_NEEDLE_DIAG_FULL all 20 as the session rendered them.
// The bench's part is checked: no frame whose view is the failure's cause
// (too few resolvable edges, end-on, faint bands). The tracker's failures
// are printed for the extraction's owners (libcal/needle's tests check it).
TEST(NeedleViewDiag, GridHolesRenderedAndClassified) {
  RenderedDiag diag(ReadBench("needle-sim"));
  const std::vector<NeedleShot> shots = RenderedDiag::Pick(GridShots(diag.bench), {0, 1, 3, 13});
  const std::map<std::string, int> counts = diag.Run(shots, GridPlate(diag.bench), true);
  int total = 0;
  for (const auto& [cls, n] : counts) std::cout << cls << ": " << n << " holes\n", total += n;
  EXPECT_EQ(total, int(shots.size()));
  EXPECT_EQ(counts.count("bench"), 0u);
}

// Stage-steps points (the bench's clutter behind) as the grid's holes:
// three by default, all 26 with CALBENCH_NEEDLE_DIAG_FULL.
TEST(NeedleViewDiag, StageStepsPointsRenderedAndClassified) {
  RenderedDiag diag(ReadBench("stage-steps-sim"));
  const std::vector<NeedleShot> shots =
      RenderedDiag::Pick(StageStepsShots(diag.bench, diag.camera.T_transducer_camera), {0, 3, 6});
  const std::map<std::string, int> counts = diag.Run(shots, Scene{}, false);
  int total = 0;
  for (const auto& [cls, n] : counts) std::cout << cls << ": " << n << " points\n", total += n;
  EXPECT_EQ(total, int(shots.size()));
  EXPECT_EQ(counts.count("bench"), 0u);
}

}  // namespace
}  // namespace calbench::rigs
