// The needle tracker's frame pipeline on ray-traced frames of the needle
// paper's camera (tests/libcal/needle/needle_test_scenes.h): the edge
// points the extraction returns, the pose, and the width check that refuses
// points which are not the needle's edges, scored against the twin's truth.
#include "rigs/tracking/needle_tracking.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "libcal/camera/opencv_api.h"
#include "libcal/needle/needle_pose.h"
#include "tests/libcal/needle/needle_test_scenes.h"

namespace calbench {
namespace {

const track_needle::TrackerCalibration& Calibration() {
  static const track_needle::TrackerCalibration c{NeedlePaperCamera(), "needle paper camera", RigidTransform(), {}};
  return c;
}

std::vector<const NeedleEdgeView*> VisibleEdges(const TrueNeedleView& truth) {
  std::vector<const NeedleEdgeView*> out;
  for (const NeedleEdgeView& e : truth.edges) {
    if (e.visible) out.push_back(&e);
  }
  return out;
}

// Points farther than `near_px` from every visible edge: not the needle's
// (the extraction's points are within 0.5 px RMS of the edges at 30-50 mm;
// at 20 mm and 40 deg, where the edge arcs are 40 px deep, up to 1.6 px off).
int FalsePoints(const std::vector<Eigen::Vector2d>& points, const TrueNeedleView& truth, double near_px = 3) {
  int n = 0;
  for (const Eigen::Vector2d& q : points) {
    bool near = false;
    for (const NeedleEdgeView* e : VisibleEdges(truth)) near = near || (e->centreline_pixel - q).norm() < near_px;
    n += !near;
  }
  return n;
}

// An extraction made from a needle's true edges (a 1.3 mm needle at
// 30-45 mm, 60 deg to the optical axis), each with the half width a needle
// shows there times width_factor.
NeedleExtraction TrueExtraction(double width_factor) {
  const LensModel& lens = Calibration().lens;
  const Eigen::Vector3d U = Eigen::Vector3d(std::sin(M_PI / 3), 0, std::cos(M_PI / 3));
  const Eigen::Vector3d P0(-8, 2, 30);
  NeedleExtraction x;
  x.found = true;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d axis = P0 + 10.0 * i * U;
    // The visible edge point: the front generator, 0.65 mm towards the camera.
    const Eigen::Vector3d to_camera = -axis - (-axis).dot(U) * U;
    NeedleEdgePoint e;
    e.pixel = lens.Project(axis + 0.65 * to_camera.normalized());
    e.to_black = i % 2 == 0;
    e.half_width_px = width_factor * NeedleHalfWidthPx(lens, axis, U, 0.65);
    x.edges.push_back(e);
  }
  return x;
}

// The width check on exact points: the true widths (and 0.8 of them, as a
// fine tuning that stops short of the silhouette measures) pass; widths of
// a needle 2.5 times as thick, or 0.4 times (a stroke on a far plane), are
// refused by name; a stray end point is dropped instead.
TEST(NeedleTracking, WidthCheckRefusesPointsThatAreNotTheNeedles) {
  for (double factor : {1.0, 0.8}) {
    const track_needle::FrameResult r = track_needle::TrackExtraction("f", TrueExtraction(factor), Calibration(), {});
    ASSERT_TRUE(r.found) << r.reason;
    EXPECT_EQ(r.edge_points_px.size(), 4u);
    EXPECT_NEAR(r.pose.points_camera.front().z(), 30, 0.01);  // the axis point, exact
  }
  for (double factor : {2.5, 0.4}) {
    const track_needle::FrameResult r = track_needle::TrackExtraction("f", TrueExtraction(factor), Calibration(), {});
    EXPECT_FALSE(r.found);
    EXPECT_EQ(r.reason.rfind(track_needle::kTooFewEdges, 0), 0u) << r.reason;
    EXPECT_NE(r.reason.find("--needle-diameter"), std::string::npos) << r.reason;
  }
  NeedleExtraction stray = TrueExtraction(1);
  stray.edges.back().half_width_px *= 3;  // a clutter step beyond the hub-side edge
  const track_needle::FrameResult r = track_needle::TrackExtraction("f", stray, Calibration(), {});
  ASSERT_TRUE(r.found) << r.reason;
  EXPECT_EQ(r.edge_points_px.size(), 3u);
  // Side-on the tip's side is a guess: the summary says what to give.
  NeedleExtraction side_on = TrueExtraction(1);
  side_on.diagnostics.tip_side_ambiguous = true;
  const track_needle::FrameResult s = track_needle::TrackExtraction("f", side_on, Calibration(), {});
  ASSERT_TRUE(s.found);
  EXPECT_TRUE(s.tip_side_uncertain);
  EXPECT_NE(track_needle::Summary(s).find("--tip-towards"), std::string::npos) << track_needle::Summary(s);
}

// The paper's poses (depth 10-50 mm x angle to the optical axis 40-90 deg x
// yaw +-30 deg x the tip 15 or 40 mm before the point imaged near the
// centre), each over its own cluttered plane.
std::vector<test::NeedleShot> PaperPoses() {
  std::vector<test::NeedleShot> out;
  int k = 0;
  for (double depth : {10, 20, 30, 40, 50}) {
    for (double angle : {40, 55, 70, 90}) {
      for (double yaw : {-30, 0, 30}) {
        for (double tip : {15, 40}) {
          test::NeedleShot s;
          s.depth_mm = depth, s.angle_deg = angle, s.azimuth_deg = yaw, s.tip_to_point_mm = tip;
          s.clutter_seed = std::uint64_t(1000 + k++);
          out.push_back(s);
        }
      }
    }
  }
  return out;
}

// At 20 mm one or two marking edges are in view (a spacing is 500-800 px
// at 70-90 deg, the needle 100 px wide): the 12 such poses over clutter, rendered
// cheaply (1 x 1 samples, a 4 px ray lattice: the counts matter, not
// sub-pixel positions). Clutter (strokes, box edges on the plane 110 mm
// away) can still give the extraction three alternating, regularly spaced
// steps; their widths then contradict the depth their pose gives (a
// stroke 2-3 px wide at 110 mm is no 1.3 mm needle at 20-100 mm), so the
// tracker refuses them as too few edges on the needle. Asserted: no false
// point in any frame the tracker accepts, and every frame without three
// edges in view refused by that name or by the extraction.
TEST(NeedleTracking, RefusesClutterWhenTooFewEdgesAreInView) {
  RenderOptions options = test::NeedleRenderOptions();
  options.samples_per_axis = 1;
  options.ray_lattice_step_px = 4;
  int frames = 0, extraction_false = 0, accepted_false = 0, width_refusals = 0;
  const std::vector<test::NeedleShot> poses = PaperPoses();
  for (std::size_t k = 0; k < poses.size(); ++k) {
    if (poses[k].depth_mm != 20 || poses[k].angle_deg < 70) continue;
    SimulatedCamera camera("needle", NeedlePaperCamera(), options);
    camera.SetScene(test::NeedleScene(poses[k]));
    const TrueNeedleView truth = camera.TrueNeedle(0);
    const NeedleExtraction x = ExtractNeedleFeatures(camera.ApplySensor(camera.RenderIrradiance(), 1));
    const track_needle::FrameResult r = track_needle::TrackExtraction("f", x, Calibration(), {});
    ++frames;
    extraction_false += x.found ? FalsePoints(x.Points(), truth) : 0;
    width_refusals += !r.found && r.reason.rfind(track_needle::kTooFewEdges, 0) == 0;
    if (std::getenv("NE2_DEBUG")) {
      std::printf("pose %zu: extraction %zu points %d false; tracker %s %zu points\n", k, x.edges.size(),
                  x.found ? FalsePoints(x.Points(), truth) : 0, r.found ? "ok" : r.reason.c_str(), r.edge_points_px.size());
      for (const NeedleEdgePoint& e : x.edges) std::printf("   (%.1f %.1f) hw %.1f\n", e.pixel.x(), e.pixel.y(), e.half_width_px);
      if (r.found) for (const auto& p : r.pose.points_camera) std::printf("   z %.1f\n", p.z());
    }
    if (r.found) {
      accepted_false += FalsePoints(r.edge_points_px, truth);
      EXPECT_GE(VisibleEdges(truth).size(), 3u) << "pose " << k;
    }
  }
  std::printf("%d frames: %d false points from the extraction, %d refused by the width check\n", frames,
              extraction_false, width_refusals);
  EXPECT_EQ(accepted_false, 0);
  EXPECT_EQ(width_refusals > 0, extraction_false > 0);
}

// ---- The sweep over the paper's poses (one-off measurement, not in the
// suite: --gtest_also_run_disabled_tests; CALBENCH_NEEDLE_SWEEP_CACHE=<dir>
// keeps the rendered frames between runs) ----


TEST(NeedleTracking, DISABLED_SweepOverThePapersPoses) {
  const char* cache = std::getenv("CALBENCH_NEEDLE_SWEEP_CACHE");
  int visible3 = 0, found3 = 0, frames3 = 0, detected3 = 0, false_pts = 0, false_far = 0, false_frames = 0;
  int tracked_false = 0, tracked_frames = 0;
  int ordered_right = 0, ordered_wrong = 0, ambiguous_right = 0, ambiguous_wrong = 0;
  int lost_undetected = 0, lost_detected = 0, lost_border = 0;
  double ss = 0;
  int matched = 0, k = 0;
  std::vector<double> width_ratios;
  const char* range = std::getenv("CALBENCH_NEEDLE_SWEEP_RANGE");  // "first,last"
  int first = 0, last = 1 << 30;
  if (range) std::sscanf(range, "%d,%d", &first, &last);
  for (const test::NeedleShot& shot : PaperPoses()) {
    const int key = k++;
    if (key < first || key > last) continue;
    SimulatedCamera camera("needle", NeedlePaperCamera(), test::NeedleRenderOptions());
    camera.SetScene(test::NeedleScene(shot));
    const TrueNeedleView truth = camera.TrueNeedle(0);
    ImageU8 image;
    const std::string path = cache ? std::string(cache) + "/f" + std::to_string(key) + ".png" : "";
    if (cache && std::filesystem::exists(path)) {
      image = ReadImage(path);
    } else {
      image = camera.ApplySensor(camera.RenderIrradiance(), 1);
      if (cache) WriteImage(path, image);
    }
    const NeedleExtraction x = ExtractNeedleFeatures(image);
    const track_needle::FrameResult tr = track_needle::TrackExtraction("sweep", x, Calibration(), {});
    const std::vector<const NeedleEdgeView*> visible = VisibleEdges(truth);
    std::vector<bool> hit(visible.size(), false);
    int bad = 0;
    for (const NeedleEdgePoint& p : x.edges) {
      double d = 1e9;
      std::size_t best = 0;
      for (std::size_t i = 0; i < visible.size(); ++i) {
        const double di = (visible[i]->centreline_pixel - p.pixel).norm();
        if (di < d) d = di, best = i;
      }
      if (d < 1.5) {
        hit[best] = true;
        ss += d * d, ++matched;
        const double want = NeedleHalfWidthPx(camera.model(), visible[best]->axis_point_camera, truth.axis.direction,
                                              0.65);
        width_ratios.push_back(p.half_width_px / want);
      } else {
        ++bad;
        false_far += d > 10;
      }
    }
    false_pts += bad;
    if (tr.found) {
      for (const Eigen::Vector2d& q : tr.edge_points_px) {
        bool near = false;
        for (const NeedleEdgeView* e : visible) near = near || (e->centreline_pixel - q).norm() < 1.5;
        tracked_false += !near;
      }
      tracked_frames += visible.size() >= 3;
    }
    false_frames += bad > 0;
    const int nvis = int(visible.size());
    const int nhit = int(std::count(hit.begin(), hit.end(), true));
    const Eigen::Vector2d tip = camera.model().Project(truth.axis.point);
    std::string missed;
    if (nvis >= 3) {
      ++frames3, visible3 += nvis, found3 += nhit, detected3 += x.found;
      for (std::size_t i = 0; i < visible.size(); ++i) {
        if (hit[i]) continue;
        const Eigen::Vector2d& q = visible[i]->centreline_pixel;
        const double border = std::min({q.x(), q.y(), 1287 - q.x(), 963 - q.y()});
        (x.found ? lost_detected : lost_undetected)++;
        lost_border += border < 20;
        missed += " [" + std::to_string(int(visible[i]->axial_mm)) + "mm b" + std::to_string(int(border)) + "]";
      }
    }
    std::string pose_widths;
    if (x.found) {
      try {
        const NeedlePose pose = NeedleAxisFromNearGenerator(
            SolveNeedlePose(camera.model(), x.Points(), NeedleMarkings::Equal(int(x.edges.size()), 10, 0)), 0.65);
        char buf[64];
        for (std::size_t i = 0; i < x.edges.size(); ++i) {
          const double want = NeedleHalfWidthPx(camera.model(), pose.points_camera[i], pose.direction_camera, 0.65);
          std::snprintf(buf, sizeof buf, " %.2f@%.0f", x.edges[i].half_width_px / want, pose.points_camera[i].z());
          pose_widths += buf;
        }
      } catch (const std::exception& e) {
        pose_widths = std::string(" pose: ") + e.what();
      }
    }
    std::string order;
    if (x.found) {
      const bool tip_first = (x.edges.front().pixel - tip).norm() < (x.edges.back().pixel - tip).norm();
      order = std::string(tip_first ? " tip-first" : " REVERSED") + (x.diagnostics.tip_side_ambiguous ? " (ambiguous)" : "");
      (tip_first ? ordered_right : ordered_wrong)++;
      if (x.diagnostics.tip_side_ambiguous) (tip_first ? ambiguous_right : ambiguous_wrong)++;
    }
    std::printf("%3d d%2.0f a%2.0f y%3.0f t%2.0f vis %d hit %d false %d found %d tip(%5.0f %5.0f) %s | %s%s | w/pose%s | tracker %s\n", key,
                shot.depth_mm, shot.angle_deg, shot.azimuth_deg, shot.tip_to_point_mm, nvis, nhit, bad, x.found,
                tip.x(), tip.y(), (x.diagnostics.tip_rule + order).c_str(), x.found ? "" : x.no_needle_reason.c_str(),
                missed.c_str(), pose_widths.c_str(), tr.found ? "ok" : tr.reason.substr(0, 60).c_str());
    if (std::getenv("CALBENCH_NEEDLE_SWEEP_VERBOSE")) {
      for (const std::string& a : x.diagnostics.attempts) std::printf("    attempt %s\n", a.c_str());
      if (!x.found && !x.diagnostics.hough_lines.empty()) {
        const NeedleExtraction h = ExtractNeedleFeatures(image, {}, x.diagnostics.hough_lines.front());
        std::printf("    from the first hough line: %s\n", h.found ? "found" : h.no_needle_reason.c_str());
        for (const auto& c : h.diagnostics.cluster_centres) std::printf("      centre (%.1f %.1f)\n", c.x(), c.y());
      }
      for (const auto& c : x.diagnostics.cluster_centres) std::printf("    centre (%.1f %.1f)\n", c.x(), c.y());
      for (const auto& l : x.diagnostics.hough_lines)
        std::printf("    hough (%.1f %.1f) dir (%.3f %.3f)\n", l.point.x(), l.point.y(), l.direction.x(), l.direction.y());
      for (const NeedleEdgePoint& p : x.edges) {
        std::printf("    edge (%.1f %.1f) %s hw %.1f strength %.1f support %d\n", p.pixel.x(), p.pixel.y(),
                    p.to_black ? "to black" : "to bare", p.half_width_px, p.strength, p.support);
      }
      for (const NeedleEdgeView& e : truth.edges) {
        if (e.centreline_pixel.x() > -300 && e.centreline_pixel.x() < 1600 && e.centreline_pixel.y() > -300 &&
            e.centreline_pixel.y() < 1300) {
          std::printf("    true %s (%.1f %.1f) %s hw %.1f\n", e.visible ? "visible" : "hidden ", e.centreline_pixel.x(),
                      e.centreline_pixel.y(), e.to_black ? "to black" : "to bare",
                      NeedleHalfWidthPx(camera.model(), e.axis_point_camera, truth.axis.direction, 0.65));
        }
      }
    }
    std::fflush(stdout);
  }
  std::printf("frames >= 3 visible %d, detected %d; edges %d / %d; false points %d (%d > 10 px) in %d frames; "
              "RMS %.3f px over %d; lost in undetected %d, in detected %d, near border %d\n",
              frames3, detected3, found3, visible3, false_pts, false_far, false_frames, std::sqrt(ss / std::max(1, matched)),
              matched, lost_undetected, lost_detected, lost_border);
  std::printf("order: %d tip first, %d reversed; flagged ambiguous: %d / %d of them\n", ordered_right, ordered_wrong,
              ambiguous_right, ambiguous_wrong);
  std::printf("tracker: %d frames with >= 3 visible tracked, %d false points accepted\n", tracked_frames,
              tracked_false);
  std::sort(width_ratios.begin(), width_ratios.end());
  if (!width_ratios.empty()) {
    std::printf("half width measured / predicted: min %.3f, 5 %% %.3f, median %.3f, 95 %% %.3f, max %.3f\n",
                width_ratios.front(), width_ratios[width_ratios.size() / 20], width_ratios[width_ratios.size() / 2],
                width_ratios[width_ratios.size() * 19 / 20], width_ratios.back());
  }
}

}  // namespace
}  // namespace calbench
