// The feature extraction on ray-traced images of the needle paper's camera
// (1288 x 964) looking at a banded 1.3 mm needle in front of cluttered
// planes (tests/libcal/needle/needle_test_scenes.h), scored against the
// twin's truth: the point where each visible band edge crosses the image
// of the needle's axis.
#include "libcal/needle/feature_extraction.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <tuple>

#include "tests/libcal/needle/needle_test_scenes.h"

namespace calbench {
namespace {

// The defaults (peak distance 100 px: markings 110-900 px apart in these
// shots; Table 1's 200 px loses the far ones at 50 mm and 45 degrees).
NeedleExtractionOptions TestOptions() { return {}; }

struct Rendered {
  std::unique_ptr<SimulatedCamera> camera;
  ImageF32 irradiance;
  TrueNeedleView truth;
  bool has_needle = false;
  ImageU8 Frame(std::uint64_t seed) const { return camera->ApplySensor(irradiance, seed); }
};

// Each shot is rendered once per test binary (~1-3 s each).
// samples 0: 2 x 2 with a needle (sub-pixel truth), 1 x 1 without.
const Rendered& Render(const test::NeedleShot& shot, int key, int samples = 0) {
  static std::map<int, Rendered> cache;
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  Rendered r;
  RenderOptions options = test::NeedleRenderOptions();
  if (!shot.with_needle) options.samples_per_axis = 1;  // clutter needs no sub-pixel truth
  if (samples > 0) options.samples_per_axis = samples;
  r.camera = std::make_unique<SimulatedCamera>("needle", NeedlePaperCamera(), options);
  r.camera->SetScene(test::NeedleScene(shot));
  r.irradiance = r.camera->RenderIrradiance();
  r.has_needle = shot.with_needle;
  if (shot.with_needle) r.truth = r.camera->TrueNeedle(0);
  return cache.emplace(key, std::move(r)).first->second;
}

// 45 mm deep, 60 degrees to the optical axis: 4 edges in view.
test::NeedleShot ShotA() {
  test::NeedleShot s;
  s.depth_mm = 45, s.angle_deg = 60, s.azimuth_deg = 10, s.tip_to_point_mm = 35, s.clutter_seed = 1;
  return s;
}
// 50 mm deep, 45 degrees, turned 30 degrees: 7 edges, the far ones small.
test::NeedleShot ShotB() {
  test::NeedleShot s;
  s.depth_mm = 50, s.angle_deg = 45, s.azimuth_deg = 30, s.tip_to_point_mm = 45, s.clutter_seed = 3;
  return s;
}

// 50 mm deep, 40 degrees (the paper's steepest), turned -30 degrees: 6
// edges over depths 2:1 apart (the tip side half as wide as the hub side).
test::NeedleShot ShotC() {
  test::NeedleShot s;
  s.depth_mm = 50, s.angle_deg = 40, s.azimuth_deg = -30, s.tip_to_point_mm = 40, s.clutter_seed = 200;
  return s;
}

std::vector<const NeedleEdgeView*> VisibleEdges(const TrueNeedleView& truth) {
  std::vector<const NeedleEdgeView*> out;
  for (const NeedleEdgeView& e : truth.edges) {
    if (e.visible) out.push_back(&e);
  }
  return out;
}

// Every extracted point must be one visible edge (nearest truth within
// 1.5 px, its direction of change right); RMS over them.
void ExpectMatchesTruth(const NeedleExtraction& r, const TrueNeedleView& truth, double* rms) {
  const std::vector<const NeedleEdgeView*> visible = VisibleEdges(truth);
  double ss = 0;
  for (const NeedleEdgePoint& p : r.edges) {
    const NeedleEdgeView* best = nullptr;
    double d = std::numeric_limits<double>::infinity();
    for (const NeedleEdgeView* e : visible) {
      if ((e->centreline_pixel - p.pixel).norm() < d) d = (e->centreline_pixel - p.pixel).norm(), best = e;
    }
    ASSERT_NE(best, nullptr);
    EXPECT_LT(d, 1.5) << "edge at " << p.pixel.transpose();
    EXPECT_EQ(p.to_black, best->to_black) << "edge at " << best->axial_mm << " mm";
    ss += d * d;
  }
  *rms = std::sqrt(ss / double(std::max<std::size_t>(1, r.edges.size())));
}

// The paper's Table 1 pipeline from a first frame (Hough initial line):
// the extracted Q_i are the visible edges to < 0.5 px RMS (the paper's
// manual comparison: 2.2 px), in order from the tip (farther from the
// camera: the narrower end), with all visible edges but one found (one
// may lie too near the image border for the fine tuning's lines). 0.5 px allows
// the sensor noise (sigma ~2-4 grey levels on steps of 30-200) and the 2 x 2
// supersampling, averaged over ~9 lines per edge.
TEST(NeedleFeatureExtraction, EdgePointsMatchTruthOnClutteredScenes) {
  int key = 0;
  for (const test::NeedleShot& shot : {ShotA(), ShotB(), ShotC()}) {
    const Rendered& r = Render(shot, key++);
    const NeedleExtraction x = ExtractNeedleFeatures(r.Frame(1), TestOptions());
    ASSERT_TRUE(x.found) << x.no_needle_reason;
    const std::size_t visible = VisibleEdges(r.truth).size();
    EXPECT_GE(x.edges.size(), visible - 1) << "shot " << key;
    double rms = 0;
    ExpectMatchesTruth(x, r.truth, &rms);
    EXPECT_LT(rms, 0.5) << "shot " << key;
    // Tip first: the first point is the edge nearest the tip.
    const Eigen::Vector2d tip_px = r.camera->model().Project(r.truth.axis.point);
    EXPECT_LT((x.edges.front().pixel - tip_px).norm(), (x.edges.back().pixel - tip_px).norm());
    EXPECT_EQ(x.diagnostics.tip_rule, "perspective");
    EXPECT_FALSE(x.diagnostics.tip_side_ambiguous) << "shot " << key;  // 40-60 deg: widths change 2:1 .. 1.3:1
    EXPECT_LT(x.centreline.Distance(VisibleEdges(r.truth)[visible / 2]->centreline_pixel), 1.5);
  }
}

// Table 3's repeatability: the same scene with fresh sensor noise, each
// frame extracted from scratch; the RMS of each point about its mean must
// be < 0.2 px (the paper: [0.11, 0.7]).
TEST(NeedleFeatureExtraction, RepeatableUnderFreshNoise) {
  const Rendered& r = Render(ShotA(), 0);
  std::vector<std::vector<Eigen::Vector2d>> runs;
  for (std::uint64_t seed = 10; seed < 16; ++seed) {
    NeedleExtractionOptions o = TestOptions();
    o.seed = seed;  // fresh random lines too
    const NeedleExtraction x = ExtractNeedleFeatures(r.Frame(seed), o);
    ASSERT_TRUE(x.found) << x.no_needle_reason;
    runs.push_back(x.Points());
  }
  for (const auto& run : runs) ASSERT_EQ(run.size(), runs.front().size());
  double ss = 0;
  int n = 0;
  for (std::size_t i = 0; i < runs.front().size(); ++i) {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& run : runs) mean += run[i];
    mean /= double(runs.size());
    for (const auto& run : runs) ss += (run[i] - mean).squaredNorm(), ++n;
  }
  EXPECT_LT(std::sqrt(ss / n), 0.2);
}

// Tracking: the previous frame's centreline replaces the Hough transform
// and gives the same points.
TEST(NeedleFeatureExtraction, TracksFromThePreviousLine) {
  const Rendered& r = Render(ShotA(), 0);
  const NeedleExtraction first = ExtractNeedleFeatures(r.Frame(1), TestOptions());
  ASSERT_TRUE(first.found) << first.no_needle_reason;
  const NeedleExtraction next = ExtractNeedleFeatures(r.Frame(2), TestOptions(), first.centreline);
  ASSERT_TRUE(next.found) << next.no_needle_reason;
  EXPECT_EQ(next.diagnostics.initial_source, "previous") ;
  EXPECT_EQ(next.diagnostics.tip_rule, "previous");
  EXPECT_TRUE(next.diagnostics.hough_lines.empty());
  ASSERT_EQ(next.edges.size(), first.edges.size());
  for (std::size_t i = 0; i < first.edges.size(); ++i) {
    EXPECT_LT((next.edges[i].pixel - first.edges[i].pixel).norm(), 0.6) << i;
  }
}

// The tip in view against a dark, plain background: the end of the bright
// needle is a step like a bare-to-black edge and continues the markings'
// alternation, one band spacing before the first edge. No black band lies
// beyond it, so it is told apart and dropped: no extracted point at the
// tip, the visible edges still found and matched to truth, the peak
// distance scaled to the spacing in view.
TEST(NeedleFeatureExtraction, TipInViewIsNotAMarkingEdge) {
  SimulatedCamera camera("needle", NeedlePaperCamera(), test::NeedleRenderOptions());
  Scene scene;
  ClutterPlane plain;
  plain.T_camera_plane = RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 110));
  plain.base_albedo = 0.08;
  scene.AddClutter(plain);
  scene.AddNeedle(NeedleThrough(Eigen::Vector3d(3.5, 0, 50), M_PI - 40 * M_PI / 180, M_PI, 12));
  camera.SetScene(scene);
  const TrueNeedleView truth = camera.TrueNeedle(0);
  const Eigen::Vector2d tip_px = camera.model().Project(truth.axis.point);
  ASSERT_TRUE(tip_px.x() > 100 && tip_px.x() < 1188 && tip_px.y() > 100 && tip_px.y() < 864) << tip_px.transpose();
  const ImageU8 frame = camera.ApplySensor(camera.RenderIrradiance(), 1);
  const NeedleExtraction x = ExtractNeedleFeatures(frame, TestOptions());
  ASSERT_TRUE(x.found) << x.no_needle_reason;
  EXPECT_TRUE(x.diagnostics.tip_step_dropped);
  EXPECT_LT((x.diagnostics.tip_step - tip_px).norm(), 25) << x.diagnostics.tip_step.transpose();
  for (const NeedleEdgePoint& p : x.edges) EXPECT_GT((p.pixel - tip_px).norm(), 100) << p.pixel.transpose();
  double rms = 0;
  ExpectMatchesTruth(x, truth, &rms);
  EXPECT_LT(rms, 0.5);
  EXPECT_EQ(x.edges.size(), VisibleEdges(truth).size());
}

// The tip in view with the image ending less than one band (or, at 50 mm,
// just over one) past it, over
// clutter (40 mm / 70 deg / yaw 30 and 50 mm / 70 deg / yaw -30, the tip
// 15 mm before the point imaged near the centre): the band partner of the
// tip's step would lie beyond the image, so the step is told from a marking
// edge by what lies beyond it (no band's body; a clutter edge there running
// on beside the needle): no point at the tip, the visible edges found.
TEST(NeedleFeatureExtraction, TipNearTheImageEndIsNotAMarkingEdge) {
  int key = 70;
  for (const auto& [angle, yaw, seed] : {std::tuple{70.0, 30.0, 1088}, std::tuple{70.0, -30.0, 1108}}) {
    test::NeedleShot shot;
    shot.depth_mm = key == 70 ? 40 : 50, shot.angle_deg = angle, shot.azimuth_deg = yaw, shot.tip_to_point_mm = 15;
    shot.clutter_seed = std::uint64_t(seed);
    const Rendered& r = Render(shot, key++, 1);
    const Eigen::Vector2d tip_px = r.camera->model().Project(r.truth.axis.point);
    ASSERT_TRUE(tip_px.x() > 0 && tip_px.x() < 1287 && tip_px.y() > 0 && tip_px.y() < 963) << tip_px.transpose();
    // The image ends before the window where a band's partner edge would be
    // looked for (0.6-1.4 spacings, the first edge's distance from the tip):
    // at 40 mm less than one spacing past the tip, at 50 mm 1.07.
    const Eigen::Vector2d first = r.truth.edges.front().centreline_pixel;
    const Eigen::Vector2d out = (tip_px - first).normalized();
    const double to_border = std::min((out.x() > 0 ? 1287 - tip_px.x() : tip_px.x()) / std::abs(out.x()),
                                      (out.y() > 0 ? 963 - tip_px.y() : tip_px.y()) / std::abs(out.y()));
    ASSERT_LT(to_border, (key == 71 ? 1.0 : 1.4) * (first - tip_px).norm()) << "shot " << key;
    const NeedleExtraction x = ExtractNeedleFeatures(r.Frame(1), TestOptions());
    ASSERT_TRUE(x.found) << x.no_needle_reason;
    for (const NeedleEdgePoint& p : x.edges) EXPECT_GT((p.pixel - tip_px).norm(), 50) << p.pixel.transpose();
    EXPECT_EQ(x.edges.size(), VisibleEdges(r.truth).size()) << "shot " << key;
    double rms = 0;
    ExpectMatchesTruth(x, r.truth, &rms);
  }
}

// No needle, no detection: cluttered planes (discs, boxes, long strokes,
// texture) of three seeds, first frame (Hough + wide search) and tracking
// from a made-up line; the reason says what was missing.
TEST(NeedleFeatureExtraction, NoFalseDetectionWithoutANeedle) {
  for (std::uint64_t seed : {4, 5, 6}) {
    test::NeedleShot shot;
    shot.with_needle = false;
    shot.clutter_seed = seed;
    const Rendered& r = Render(shot, 100 + int(seed));
    const NeedleExtraction x = ExtractNeedleFeatures(r.Frame(1), TestOptions());
    EXPECT_FALSE(x.found) << "seed " << seed << ": " << x.edges.size() << " edges";
    EXPECT_FALSE(x.no_needle_reason.empty());
    EXPECT_TRUE(x.edges.empty());
    EXPECT_TRUE(x.diagnostics.wide_search);
    const NeedleExtraction t = ExtractNeedleFeatures(
        r.Frame(2), TestOptions(), ImageLine2{{644, 482}, Eigen::Vector2d(1, 0.2).normalized()});
    EXPECT_FALSE(t.found) << "seed " << seed;
  }
}

// 30 mm deep, nearly side-on: two edges in view, fewer than the pose
// needs, so "no needle" with the count in the reason.
TEST(NeedleFeatureExtraction, TwoEdgesInViewAreNotEnough) {
  test::NeedleShot shot;
  shot.depth_mm = 30, shot.angle_deg = 75, shot.azimuth_deg = -25, shot.tip_to_point_mm = 45;
  shot.clutter_seed = 2;
  const Rendered& r = Render(shot, 50, 1);  // the count matters, not sub-pixel positions
  ASSERT_EQ(VisibleEdges(r.truth).size(), 2u);
  const NeedleExtraction x = ExtractNeedleFeatures(r.Frame(1), TestOptions());
  EXPECT_FALSE(x.found) << x.edges.size() << " edges";
  EXPECT_NE(x.no_needle_reason.find("3 needed"), std::string::npos) << x.no_needle_reason;
}

// Side-on (90 deg, 40 mm, three edges in view) the needle's width does not
// change along it: perspective cannot tell the tip's side, and the result
// says so; the hint (the tip towards -x, where the twin puts it) decides.
TEST(NeedleFeatureExtraction, SideOnNeedleNeedsTheTipHint) {
  test::NeedleShot shot;
  shot.depth_mm = 40, shot.angle_deg = 90, shot.azimuth_deg = 0, shot.tip_to_point_mm = 40;
  shot.clutter_seed = 1093;
  const Rendered& r = Render(shot, 60, 1);
  ASSERT_EQ(VisibleEdges(r.truth).size(), 3u);
  const NeedleExtraction x = ExtractNeedleFeatures(r.Frame(1), TestOptions());
  ASSERT_TRUE(x.found) << x.no_needle_reason;
  EXPECT_EQ(x.diagnostics.tip_rule, "perspective");
  EXPECT_TRUE(x.diagnostics.tip_side_ambiguous);
  NeedleExtractionOptions hinted = TestOptions();
  hinted.tip_towards = Eigen::Vector2d(-1, 0);
  const NeedleExtraction h = ExtractNeedleFeatures(r.Frame(1), hinted);
  ASSERT_TRUE(h.found) << h.no_needle_reason;
  EXPECT_EQ(h.diagnostics.tip_rule, "hint");
  EXPECT_FALSE(h.diagnostics.tip_side_ambiguous);
  EXPECT_LT(h.edges.front().pixel.x(), h.edges.back().pixel.x());  // the tip end first
}

// An image too small to search is refused with the reason; a blank one
// has no needle.
TEST(NeedleFeatureExtraction, RefusesBadImages) {
  const NeedleExtraction tiny = ExtractNeedleFeatures(ImageU8(8, 8, 100));
  EXPECT_FALSE(tiny.found);
  EXPECT_NE(tiny.no_needle_reason.find("not searched"), std::string::npos) << tiny.no_needle_reason;
  const NeedleExtraction flat = ExtractNeedleFeatures(ImageU8(640, 480, 100));
  EXPECT_FALSE(flat.found);
  EXPECT_FALSE(flat.no_needle_reason.empty());
}

}  // namespace
}  // namespace calbench

