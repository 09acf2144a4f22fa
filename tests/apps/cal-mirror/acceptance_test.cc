// Image-based acceptance of the mirror calibration: ray-traced renders of a
// back-silvered 2 mm mirror (n_g 1.52) in 10 poses, the needle paper's
// camera, sensor noise sigma = 2 grey levels; detection, closed form and
// refinement exactly as cal-mirror runs them, scored against the truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <memory>

#include "apps/cal-mirror/render.h"
#include "libcal/mirror/detection.h"
#include "libcal/mirror/refinement.h"
#include "libcal/mirror/simulation.h"
#include "tests/libcal/mirror/test_rig.h"

namespace calbench {
namespace {

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
  return v[v.size() / 2];
}

class MirrorAcceptance : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    rig_ = new MirrorRig(test::StandardRig());
    rig_->mirror.board_thickness_mm = 0.15;  // the fixture's nominal
    setup_ = new MirrorSetup(test::SetupFor(*rig_));
    poses_ = new std::vector<RigidTransform>(
        GenerateMirrorPoses(setup_->lens, *rig_, {.num_poses = 10, .seed = 11}));
    const auto start = std::chrono::steady_clock::now();
    renderer_ = new MirrorBenchRenderer(setup_->lens, *rig_, {});
    renderer_->Render(*poses_);
    std::fprintf(stderr, "rendered %zu images in %.1f s\n", poses_->size(),
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  static void TearDownTestSuite() {
    delete renderer_;
    delete poses_;
    delete setup_;
    delete rig_;
  }

  // Detection of all images of one noise seed, as cal-mirror runs it.
  static std::vector<RawMirrorView> Detect(std::uint64_t seed) {
    const auto start = std::chrono::steady_clock::now();
    std::vector<RawMirrorView> raws;
    for (int i = 0; i < renderer_->size(); ++i) {
      raws.push_back(DetectMirrorView(renderer_->Image(i, seed * 100 + std::uint64_t(i)),
                                      setup_->mirror_board, setup_->transducer_board,
                                      "image " + std::to_string(i)));
    }
    std::fprintf(stderr, "seed %llu: detected in %.1f s\n", (unsigned long long)seed,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    return raws;
  }
  // Closed form per image under a setup (slab model).
  static std::vector<MirrorView> Prepare(const MirrorSetup& setup,
                                         const std::vector<RawMirrorView>& raws) {
    std::vector<MirrorView> views;
    for (const RawMirrorView& raw : raws) {
      const ViewOutcome out = PrepareView(setup, raw);
      EXPECT_TRUE(out.view) << out.message;
      if (out.view) views.push_back(*out.view);
    }
    return views;
  }

  static MirrorRig* rig_;
  static MirrorSetup* setup_;
  static std::vector<RigidTransform>* poses_;
  static MirrorBenchRenderer* renderer_;
};

MirrorRig* MirrorAcceptance::rig_ = nullptr;
MirrorSetup* MirrorAcceptance::setup_ = nullptr;
std::vector<RigidTransform>* MirrorAcceptance::poses_ = nullptr;
MirrorBenchRenderer* MirrorAcceptance::renderer_ = nullptr;

// The solver's forward model (VirtualPoint) and the ray tracer agree on
// where the reflected corners appear: the truth includes the slab.
TEST_F(MirrorAcceptance, ForwardModelMatchesTheRayTracedTruth) {
  for (int i = 0; i < renderer_->size(); ++i) {
    const RawMirrorView model = ProjectMirrorView(setup_->lens, *rig_, (*poses_)[std::size_t(i)],
                                                  SlabModel::kRefraction, "");
    const auto truth = renderer_->TrueReflectedCorners(i);
    ASSERT_EQ(truth.size(), model.transducer_board_px->size());
    for (std::size_t k = 0; k < truth.size(); ++k) {
      EXPECT_LT((truth[k] - (*model.transducer_board_px)[k]).norm(), 1e-3) << i << " " << k;
    }
  }
}

TEST_F(MirrorAcceptance, ErrorWithinReportedCovarianceOver30Seeds) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<double> mm, deg, chi2;
  int consistent = 0;
  const int seeds = 30;
  for (int seed = 0; seed < seeds; ++seed) {
    const auto views = Prepare(*setup_, Detect(std::uint64_t(seed)));
    ASSERT_EQ(views.size(), poses_->size());
    const MirrorCalibration cal = RefineMirrorCalibration(*setup_, views, {.leave_one_out = false});
    const Vector6d e = PoseError(cal.T_camera_transducerboard, rig_->T_camera_transducerboard);
    chi2.push_back(Mahalanobis2(e, cal.covariance));
    consistent += chi2.back() < 16.81 ? 1 : 0;  // chi^2_6, 99 %
    mm.push_back(e.tail<3>().norm());
    deg.push_back(e.head<3>().norm() * 180 / 3.141592653589793);
    if (seed == 0) {
      std::printf("seed 0: residual sigma %.3f px, 1-sigma %.3f mm / %.4f deg\n",
                  cal.residual_sigma_px, cal.SigmaTranslationMm().norm(),
                  cal.SigmaRotationRad().norm() * 180 / 3.141592653589793);
    }
  }
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("30 seeds in %.1f s: chi2 < 16.81 in %d/30, median chi2 %.2f, median error %.3f mm "
              "%.4f deg, max %.3f mm %.4f deg\n",
              secs, consistent, Median(chi2), Median(mm), Median(deg),
              *std::max_element(mm.begin(), mm.end()), *std::max_element(deg.begin(), deg.end()));
  EXPECT_GE(consistent, 27);
  EXPECT_LT(Median(mm), 0.4);
  EXPECT_LT(Median(deg), 0.2);
  EXPECT_GT(Median(chi2), 1.0);  // a grossly inflated covariance would fail here
}

// The same images solved with the glass ignored (delta = 0) and with the
// naive delta = t_g. Ignoring a 2 mm / 1.52 slab puts each reflecting plane
// ~1.3 mm too near the camera, so the mirrored board comes out ~2.6 mm too
// near along the mirror normal; delta = t_g overshoots by 2 (t_g - t_g/n_g)
// ~ 1.4 mm the other way. Both far outside the reported covariance.
TEST_F(MirrorAcceptance, IgnoringOrMismodellingTheGlassIsBiased) {
  Eigen::Vector3d mean_normal = Eigen::Vector3d::Zero();
  for (const RigidTransform& T : *poses_) mean_normal -= T.rotation().col(2);
  mean_normal.normalize();
  const auto raws = Detect(1000);
  for (SlabModel slab : {SlabModel::kRefraction, SlabModel::kIgnored, SlabModel::kGlassThickness}) {
    MirrorSetup setup = *setup_;
    setup.slab = slab;
    const MirrorCalibration cal =
        RefineMirrorCalibration(setup, Prepare(setup, raws), {.leave_one_out = false});
    const Vector6d e = PoseError(cal.T_camera_transducerboard, rig_->T_camera_transducerboard);
    const double along = e.tail<3>().dot(mean_normal);
    std::printf("%-16s error along the mean normal %+.3f mm, |t| %.3f mm, chi2 %.1f\n",
                SlabModelName(slab).c_str(), along, e.tail<3>().norm(),
                Mahalanobis2(e, cal.covariance));
    switch (slab) {
      case SlabModel::kRefraction: EXPECT_LT(std::abs(along), 0.2); break;
      case SlabModel::kIgnored: EXPECT_LT(along, -1.0); break;
      case SlabModel::kGlassThickness: EXPECT_GT(along, 0.7); break;
    }
    if (slab != SlabModel::kRefraction) {
      EXPECT_GT(Mahalanobis2(e, cal.covariance), 100);
    }
  }
}

}  // namespace
}  // namespace calbench
