// Acceptance on the ray-traced twin: the needle paper's camera
// (NeedlePaperCamera, 1288 x 964, OPENCV5) viewing a 10 x 7 (inner
// corners) 30 mm chessboard and a 6 x 6 tag36h11 AprilGrid, read noise
// sigma = 2 grey levels. The noise-free irradiance of each view is rendered
// once; noise seeds are drawn with ApplySensor.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numeric>
#include <thread>

#include "libcal/camera/apriltag_api.h"
#include "libcal/camera/opencv_api.h"
#include "libcal/camera/tag_corners.h"
#include "libcal/intrinsics/mrcal_solver.h"
#include "libcal/intrinsics/uncertainty.h"
#include "rigs/camera/pose_generator.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench {
namespace {

constexpr int kViews = 25;

struct Rendered {
  std::vector<ImageF32> irradiance;
  std::vector<TrueCornerViews> truth;
};

Rendered Render(const TargetPattern& pattern, const PoseGeneratorOptions& poses) {
  SimulatedCamera cam("sim", NeedlePaperCamera());
  Rendered r;
  for (const RigidTransform& T : GeneratePoses(cam.model(), pattern, poses)) {
    Scene scene;
    scene.AddTarget(pattern, T);
    cam.SetScene(scene);
    r.irradiance.push_back(cam.RenderIrradiance());
    r.truth.push_back(cam.TrueCorners(0));
  }
  return r;
}

const Rendered& Chessboards() {
  static const Rendered r = [] {
    PoseGeneratorOptions o;
    o.num_poses = kViews;
    o.seed = 7;
    return Render(ChessboardPattern{10, 7, 30, 30}, o);
  }();
  return r;
}

// The renderer's default grid: no corner squares (libapriltag 3.3 detects
// few tags when Kalibr's corner squares touch the tag corners).
AprilGridPattern Grid() { return AprilGridPattern{}; }

// Edge pixels resampled 16 x 16 (RenderOptions::edge_samples_per_axis):
// a tag's L-corners are extrapolated from its edges, so the sampler's
// error in an edge's drawn position reaches the corners, and no detector
// can recover it (a camera's pixels integrate area exactly). Measured with
// 4 x 4 samples alone: on the regular 4 x 4 grid a near-axis-aligned edge
// moved in quarter-pixel steps (a +-10 grey-level sawtooth in the edge
// fits' residuals) and single corners were off by 0.2 px (7 tags >= 0.1
// px); with the n-rooks 4 x 4 pattern the worst tag was 0.1003 px.
const Rendered& AprilGrids() {
  static const Rendered r = [] {
    PoseGeneratorOptions o;
    o.num_poses = kViews;
    o.seed = 11;
    o.require_full_view = false;  // a third partly outside the image
    o.view_from_plus_z = true;    // Kalibr's front face: tags read correctly
    RenderOptions ro;
    ro.edge_samples_per_axis = 16;
    SimulatedCamera cam("sim", NeedlePaperCamera(), ro);
    Rendered out;
    for (const RigidTransform& T : GeneratePoses(cam.model(), Grid(), o)) {
      Scene scene;
      scene.AddTarget(Grid(), T);
      cam.SetScene(scene);
      out.irradiance.push_back(cam.RenderIrradiance());
      out.truth.push_back(cam.TrueCorners(0));
    }
    return out;
  }();
  return r;
}

IntrinsicsProblem Detect(const Rendered& r, const CalibrationTarget& target, std::uint64_t seed) {
  SimulatedCamera cam("sim", NeedlePaperCamera());
  IntrinsicsProblem p{target, cam.imager(), {}};
  for (std::size_t v = 0; v < r.irradiance.size(); ++v) {
    const ImageU8 image = cam.ApplySensor(r.irradiance[v], seed * 1000 + v);
    std::optional<BoardDetection> d;
    if (target.IsChessboard()) d = DetectChessboard(image, std::get<ChessboardSpec>(target.spec));
    else d = DetectAprilGrid(image, std::get<AprilGridSpec>(target.spec));
    if (d) p.views.push_back({"view" + std::to_string(v), *d});
  }
  return p;
}

// One simulated calibration session per seed: its own 25 poses (the pose
// generator's seed) and its own sensor noise. A fresh set of poses makes
// every error of the session random, including the corners' systematic
// errors (renderer aliasing, ~0.01 px): with the same poses in every seed
// they would repeat identically and only the sensor noise would spread.
// Detected as cal-intrinsics --images detects (SB first, then the classic
// locator): the refined corners depend slightly on the locator's start
// (through the refinement's local maps), and this test is about what the
// tool reports.
IntrinsicsProblem SimulatedSession(const CalibrationTarget& target, std::uint64_t seed) {
  const ChessboardPattern board{10, 7, 30, 30};
  SimulatedCamera cam("sim", NeedlePaperCamera());
  PoseGeneratorOptions o;
  o.num_poses = kViews;
  o.seed = seed;
  IntrinsicsProblem p{target, cam.imager(), {}};
  const std::vector<RigidTransform> poses = GeneratePoses(cam.model(), board, o);
  for (std::size_t v = 0; v < poses.size(); ++v) {
    Scene scene;
    scene.AddTarget(board, poses[v]);
    cam.SetScene(scene);
    const ImageU8 image = cam.ApplySensor(cam.RenderIrradiance(), seed * 1000 + v);
    const auto d = DetectChessboard(image, std::get<ChessboardSpec>(target.spec));
    if (d) p.views.push_back({"view" + std::to_string(v), *d});
  }
  return p;
}

// Sessions for seeds first, first + 1, ..., rendered and detected on two
// threads (rendering ~0.4 s and detection ~0.3 s per view).
std::vector<IntrinsicsProblem> SimulatedSessions(const CalibrationTarget& target, std::uint64_t first, int count) {
  std::vector<IntrinsicsProblem> out(std::size_t(count), IntrinsicsProblem{target, {}, {}});
  const auto work = [&](int start) {
    for (int k = start; k < count; k += 2) out[std::size_t(k)] = SimulatedSession(target, first + std::uint64_t(k));
  };
  std::thread other(work, 1);
  work(0);
  other.join();
  return out;
}

void ExpectWithin3Sigma(const IntrinsicsSolution& s) {
  const LensModel truth = NeedlePaperCamera();
  const auto sigma = s.IntrinsicsSigma();
  for (std::size_t i = 0; i < sigma.size(); ++i) {
    EXPECT_LT(std::abs(s.model.intrinsics()[i] - truth.intrinsics()[i]), 3 * sigma[i])
        << "intrinsic " << i << ": " << s.model.intrinsics()[i] << " vs " << truth.intrinsics()[i]
        << " +- " << sigma[i];
  }
}

// Solved as mrcal-calibrate-cameras --skip-regularization: with corners
// good to ~0.01 px mrcal 2.2's regularisation (scaled for ~1 px) biases
// k1..k3 by ~2.5 sigma and cx, cy by 1-2 sigma towards the imager centre,
// the same in every session (see IntrinsicsOptions::regularization).
TEST(SimulatedChessboard, WithinUncertaintyAndSpreadMatchesSigma) {
  const CalibrationTarget target = MakeTarget(ChessboardSpec{10, 7, 30});
  IntrinsicsOptions o;
  o.regularization = false;
  constexpr int kSeeds = 20;
  std::vector<std::vector<double>> estimates(NeedlePaperCamera().intrinsics().size()),
      sigmas(estimates.size());
  const IntrinsicsProblem first = Detect(Chessboards(), target, 1);
  ASSERT_GE(first.views.size(), 20u);
  {
    const IntrinsicsSolution s = SolveIntrinsicsMrcal(first, o);
    ExpectWithin3Sigma(s);
    // The valid region: where the reported projection uncertainty (at
    // infinity, mrcal mean-frames) is below 0.1 / 3 px, so a difference to
    // the truth under 0.1 px is a 3-sigma claim there. mrcal's default
    // threshold (1 x the observation sigma, ~0.008 px with these corners)
    // leaves it empty at this geometry: the centre's sigma is ~3 x the
    // observation sigma with 25 views. The region must cover most of the
    // image, and the difference to the truth (the implied rotation fitted
    // out, as mrcal-show-projection-diff does) must stay under 0.1 px in
    // it and within 3 sigma everywhere.
    const UncertaintyMap mrcal_default = ComputeUncertaintyMap(s, 32, 24, 0);
    const UncertaintyMap map = ComputeUncertaintyMap(s, 32, 24, 0.1 / 3);
    const ProjectionDiff d = CompareProjections(s.model, NeedlePaperCamera(), 32, 24, map.valid, 0, true);
    const auto region_cells = std::count(map.valid.begin(), map.valid.end(), 1);
    std::printf("chessboard: sigma_obs %.4f px, centre sigma %.4f px, mrcal-default region %ld cells, "
                "valid region (sigma < 0.033 px) %ld of %zu cells, diff to truth there rms %.4f max %.4f px\n",
                s.sigma_px, map.centre_sigma_px,
                long(std::count(mrcal_default.valid.begin(), mrcal_default.valid.end(), 1)), long(region_cells),
                map.valid.size(), d.rms_px, d.max_px);
    EXPECT_GT(double(region_cells), 0.5 * double(map.valid.size()));
    EXPECT_LT(d.max_px, 0.1);
    const ProjectionDiff everywhere =
        CompareProjections(s.model, NeedlePaperCamera(), 32, 24, std::vector<std::uint8_t>(map.valid.size(), 1), 0, true);
    for (std::size_t i = 0; i < map.sigma_px.size(); ++i) {
      EXPECT_LT(everywhere.diff_px[i], 3 * map.sigma_px[i]) << "cell " << i;
    }
  }
  // 20 sessions: the spread of each intrinsic against the RMS of its
  // reported sigma (each session reports its own). With 20 samples the
  // spread itself is known to ~16 % (1 sigma), so 30 % is a ~2 sigma band.
  const std::vector<IntrinsicsProblem> sessions = SimulatedSessions(target, 100, kSeeds);
  for (const IntrinsicsProblem& session : sessions) {
    ASSERT_GE(session.views.size(), 20u);
    const IntrinsicsSolution s = SolveIntrinsicsMrcal(session, o);
    for (std::size_t i = 0; i < estimates.size(); ++i) {
      estimates[i].push_back(s.model.intrinsics()[i]);
      sigmas[i].push_back(s.IntrinsicsSigma()[i]);
    }
  }
  const LensModel truth = NeedlePaperCamera();
  int beyond_3_sigma = 0;
  for (std::size_t i = 0; i < estimates.size(); ++i) {
    const double mean = std::accumulate(estimates[i].begin(), estimates[i].end(), 0.0) / kSeeds;
    double var = 0, sigma2 = 0;
    for (int k = 0; k < kSeeds; ++k) {
      var += std::pow(estimates[i][std::size_t(k)] - mean, 2);
      sigma2 += std::pow(sigmas[i][std::size_t(k)], 2);
      beyond_3_sigma += std::abs(estimates[i][std::size_t(k)] - truth.intrinsics()[i]) > 3 * sigmas[i][std::size_t(k)];
    }
    const double spread = std::sqrt(var / (kSeeds - 1));
    const double reported = std::sqrt(sigma2 / kSeeds);
    std::printf("intrinsic %zu: spread %.5g reported %.5g ratio %.2f, mean error %.2f sigma\n", i, spread,
                reported, spread / reported, (mean - truth.intrinsics()[i]) / reported);
    EXPECT_NEAR(spread / reported, 1.0, 0.3) << "intrinsic " << i;
  }
  // 9 intrinsics x 20 sessions: 0.5 expected beyond 3 sigma if sigma is right.
  EXPECT_LE(beyond_3_sigma, 3);
}

CalibrationTarget GridTarget() {
  const AprilGridPattern g = Grid();
  return MakeTarget(AprilGridSpec{g.tag_cols, g.tag_rows, g.tag_size_mm, g.tag_spacing_ratio, g.first_id});
}

// RMS of tag t's 4 corners against the ray-traced truth, px.
double TagRms(const BoardDetection& d, const std::vector<CornerView>& truth, int t) {
  double sum = 0;
  for (std::size_t c = std::size_t(4 * t); c < std::size_t(4 * t + 4); ++c) {
    sum += (d.pixels[c] - truth[c].pixel).squaredNorm();
  }
  return std::sqrt(sum / 4);
}

TEST(SimulatedAprilGrid, CornersAccurateOverall) {
  const CalibrationTarget target = GridTarget();
  const IntrinsicsProblem p = Detect(AprilGrids(), target, 1);
  ASSERT_GE(p.views.size(), 20u);
  // Per tag: RMS of its 4 corners against the ray-traced truth.
  int tags = 0, partial_views = 0, over = 0;  // over: tags >= 0.1 px
  double worst = 0, total = 0;
  for (const auto& view : p.views) {
    const int v = std::stoi(view.name.substr(4));
    const auto& truth = AprilGrids().truth[std::size_t(v)].direct;
    if (view.detection.NumValid() < target.NumCorners()) ++partial_views;
    for (int t = 0; t < target.NumCorners() / 4; ++t) {
      if (!view.detection.IsValid(std::size_t(4 * t))) continue;
      const double rms = TagRms(view.detection, truth, t);
      worst = std::max(worst, rms);
      total += 4 * rms * rms;
      over += rms >= 0.1;
      ++tags;
    }
  }
  EXPECT_GT(tags, 500);
  EXPECT_GE(partial_views, 5);
  const double rms = std::sqrt(total / (4.0 * tags));
  std::printf("AprilGrid corners: %d tags in %zu views, RMS %.4f px, worst tag %.4f px, %d tags >= 0.1 px\n",
              tags, p.views.size(), rms, worst, over);
  EXPECT_LT(rms, 0.1) << "RMS over all tag corners, px";
}

// Every kept tag's 4-corner RMS against the ray-traced truth below 0.1 px.
void ExpectEveryTagWithinTenthPixel(const IntrinsicsProblem& p, const CalibrationTarget& target) {
  for (const auto& view : p.views) {
    const auto& truth = AprilGrids().truth[std::size_t(std::stoi(view.name.substr(4)))].direct;
    for (int t = 0; t < target.NumCorners() / 4; ++t) {
      if (!view.detection.IsValid(std::size_t(4 * t))) continue;
      EXPECT_LT(TagRms(view.detection, truth, t), 0.1) << view.name << " tag " << t;
    }
  }
}

// DetectAprilGrid refines every tag from its border edges
// (RefineTagCorners): 679 tags, 0.029 px RMS, worst tag 0.095 px
// (libapriltag's own corners: 0.093 px RMS, worst tag 0.31 px, 164 tags
// >= 0.1 px).
TEST(SimulatedAprilGrid, EveryTagWithinTenthPixel) {
  const CalibrationTarget target = GridTarget();
  const IntrinsicsProblem p = Detect(AprilGrids(), target, 1);
  ASSERT_GE(p.views.size(), 20u);
  ExpectEveryTagWithinTenthPixel(p, target);
}

// The refined corners leave no bias the board model cannot absorb: solved
// without mrcal's regularisation every intrinsic is within 3 sigma
// (measured: within 2.1 sigma, cx off by 0.18 px). With mrcal's
// regularisation (IntrinsicsOptions{}) the solve is biased whatever the
// corners: on the TRUE corners of the same tags cx comes out -4.5 px,
// cy -2.5 px (67 and 42 sigma; residual 0.008 px); see
// IntrinsicsOptions::regularization.
TEST(SimulatedAprilGrid, IntrinsicsWithin3SigmaUnregularised) {
  const IntrinsicsProblem p = Detect(AprilGrids(), GridTarget(), 1);
  IntrinsicsOptions o;
  o.regularization = false;
  ExpectWithin3Sigma(SolveIntrinsicsMrcal(p, o));
}

}  // namespace
}  // namespace calbench

namespace calbench {
namespace {

// Diagnostic: libapriltag's corners vs the edge-fit refinement
// (RefineTagCorners), and the solve on the true corners of the same tags,
// which separates corner errors from the solver's own.
IntrinsicsProblem DetectGrids(const CalibrationTarget& target, const AprilGridDetectOptions& o) {
  SimulatedCamera cam("sim", NeedlePaperCamera());
  IntrinsicsProblem p{target, cam.imager(), {}};
  for (std::size_t v = 0; v < AprilGrids().irradiance.size(); ++v) {
    const ImageU8 image = cam.ApplySensor(AprilGrids().irradiance[v], 1000 + v);
    const auto d = DetectAprilGrid(image, std::get<AprilGridSpec>(target.spec), o);
    if (d) p.views.push_back({"view" + std::to_string(v), *d});
  }
  return p;
}

void PrintCornerStats(const char* label, const IntrinsicsProblem& p) {
  int tags = 0, over = 0;
  double total = 0, worst = 0, mx = 0, my = 0;
  for (const auto& view : p.views) {
    const auto& truth = AprilGrids().truth[std::size_t(std::stoi(view.name.substr(4)))].direct;
    for (std::size_t t = 0; 4 * t < view.detection.pixels.size(); ++t) {
      if (!view.detection.IsValid(4 * t)) continue;
      double sum = 0;
      for (std::size_t k = 0; k < 4; ++k) {
        const Eigen::Vector2d e = view.detection.pixels[4 * t + k] - truth[4 * t + k].pixel;
        sum += e.squaredNorm();
        mx += e.x();
        my += e.y();
      }
      total += sum;
      worst = std::max(worst, std::sqrt(sum / 4));
      over += std::sqrt(sum / 4) >= 0.1;
      ++tags;
    }
  }
  std::printf("%s: %d tags, rms %.4f px, worst tag %.4f px, %d tags >= 0.1 px, mean error (%.4f, %.4f) px\n",
              label, tags, std::sqrt(total / (4.0 * tags)), worst, over, mx / (4.0 * tags), my / (4.0 * tags));
}

void PrintIntrinsics(const char* label, const IntrinsicsProblem& p, const IntrinsicsOptions& o = {}) {
  const IntrinsicsSolution s = SolveIntrinsicsMrcal(p, o);
  const LensModel truth = NeedlePaperCamera();
  const auto sigma = s.IntrinsicsSigma();
  std::printf("%s: rms %.4f px, sigma_obs %.4f px; error/sigma:", label, s.rms_px, s.sigma_px);
  for (std::size_t i = 0; i < sigma.size(); ++i) {
    std::printf(" %.2f", (s.model.intrinsics()[i] - truth.intrinsics()[i]) / sigma[i]);
  }
  std::printf("; cx error %.3f px cy error %.3f px\n", s.model.cx() - truth.cx(), s.model.cy() - truth.cy());
}

TEST(SimulatedAprilGrid, DISABLED_CornerDiagnostics) {
  const CalibrationTarget target = GridTarget();
  AprilGridDetectOptions raw_options;
  raw_options.refine_edges = false;
  const IntrinsicsProblem raw = DetectGrids(target, raw_options);
  const IntrinsicsProblem refined = DetectGrids(target, {});
  {
    SimulatedCamera cam("sim", NeedlePaperCamera());
    // Refinement variants against the default (first): tags refined, RMS,
    // tags >= 0.1 px; then the default's tags above 0.07 px, with the true
    // edges' bend (distortion) for comparison.
    std::vector<TagCornerOptions> variants(6);
    variants[1].min_curved_edge_px = 1e9;
    variants[2].min_curved_edge_px = 50;
    variants[3].min_curved_edge_px = 30;
    variants[4].min_corner_guard_px = 1.5;
    variants[4].corner_guard_sigmas = 2.5;
    variants[5].level_guard_sigmas = 1.5;
    std::vector<int> ok(variants.size()), over(variants.size());
    std::vector<double> ss(variants.size());
    int n = 0;
    for (std::size_t v = 0; v < AprilGrids().irradiance.size(); ++v) {
      const ImageU8 image = cam.ApplySensor(AprilGrids().irradiance[v], 1000 + v);
      for (const auto& tag : DetectTag36h11(image, {1.0, 0, 1})) {
        ++n;
        for (std::size_t i = 0; i < variants.size(); ++i) {
          const auto r = RefineTagCorners(image, tag.corners, variants[i]);
          if (!r) continue;
          ++ok[i];
          double sum = 0;
          for (std::size_t k = 0; k < 4; ++k)
            sum += (r->corners[k] - AprilGrids().truth[v].direct[std::size_t(4 * tag.id) + k].pixel).squaredNorm();
          ss[i] += sum;
          over[i] += std::sqrt(sum / 4) >= 0.1;
        }
        const auto r = RefineTagCorners(image, tag.corners);
        if (!r) continue;
        double sum = 0, sum0 = 0, edge = 1e9;
        for (std::size_t k = 0; k < 4; ++k) {
          sum += (r->corners[k] - AprilGrids().truth[v].direct[std::size_t(4 * tag.id) + k].pixel).squaredNorm();
          sum0 += (tag.corners[k] - AprilGrids().truth[v].direct[std::size_t(4 * tag.id) + k].pixel).squaredNorm();
          edge = std::min(edge, (tag.corners[k] - tag.corners[(k + 1) % 4]).norm());
        }
        if (std::sqrt(sum / 4) > 0.07) {
          std::printf("view %zu tag %d: rms %.3f (libapriltag %.3f) edge %.1f px blur %.3f residual %.2f; errors", v, tag.id,
                      std::sqrt(sum / 4), std::sqrt(sum0 / 4), edge, r->blur_sigma_px, r->residual_grey);
          for (std::size_t k = 0; k < 4; ++k) {
            const Eigen::Vector2d e = r->corners[k] - AprilGrids().truth[v].direct[std::size_t(4 * tag.id) + k].pixel;
            std::printf(" (%.2f %.2f)", e.x(), e.y());
          }
          std::printf(" at (%.0f %.0f)\n", tag.corners[0].x(), tag.corners[0].y());
          // True edge shape: projections along each 3D edge vs its chord.
          PoseGeneratorOptions po;
          po.num_poses = kViews;
          po.seed = 11;
          po.require_full_view = false;
          po.view_from_plus_z = true;
          const RigidTransform T = GeneratePoses(cam.model(), Grid(), po)[v];
          const auto obj = CornerPoints(Grid());
          for (std::size_t k = 0; k < 4; ++k) {
            const Eigen::Vector3d A = obj[std::size_t(4 * tag.id) + k], B = obj[std::size_t(4 * tag.id) + (k + 1) % 4];
            const Eigen::Vector2d a = cam.model().Project(T * A), b = cam.model().Project(T * B);
            const Eigen::Vector2d n = Eigen::Vector2d(-(b - a).y(), (b - a).x()).normalized();
            std::printf("   edge %zu deviation from chord:", k);
            for (double f : {0.1, 0.25, 0.5, 0.75, 0.9}) std::printf(" %.3f", (cam.model().Project(T * (A + f * (B - A))) - a).dot(n));
            std::printf("\n");
          }
        }
      }
    }
    std::printf("refined of %d tags:", n);
    for (std::size_t i = 0; i < ok.size(); ++i) std::printf(" %d (rms %.4f, %d >= 0.1)", ok[i], std::sqrt(ss[i] / (4.0 * ok[i])), over[i]);
    std::printf("\n");
  }
  PrintCornerStats("libapriltag", raw);
  PrintCornerStats("edge fit", refined);
  for (const IntrinsicsProblem* p : {&raw, &refined}) {
    IntrinsicsProblem truth = *p;
    for (auto& view : truth.views) {
      const auto& t = AprilGrids().truth[std::size_t(std::stoi(view.name.substr(4)))].direct;
      for (std::size_t c = 0; c < t.size(); ++c) view.detection.pixels[c] = t[c].pixel;
    }
    PrintIntrinsics(p == &raw ? "libapriltag" : "edge fit", *p);
    PrintIntrinsics(p == &raw ? "truth, libapriltag's tags" : "truth, edge fit's tags", truth);
    IntrinsicsOptions o;
    o.regularization = false;
    PrintIntrinsics(p == &raw ? "libapriltag, no regularisation" : "edge fit, no regularisation", *p, o);
    if (p != &raw) continue;
    o = {};
    o.regularization = false;
    PrintIntrinsics("truth, no regularisation", truth, o);
    o = {};
    o.solve_board_warp = false;
    PrintIntrinsics("truth, no board warp", truth, o);
    o = {};
    o.reject_outliers = false;
    PrintIntrinsics("truth, no outlier rejection", truth, o);
    o.regularization = false;
    o.solve_board_warp = false;
    PrintIntrinsics("truth, none of the three", truth, o);
  }
}

}  // namespace
}  // namespace calbench
