#include "apps/cal-mirror/render.h"

#include "rigs/camera/scene.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench {

struct MirrorBenchRenderer::Impl {
  MirrorRig rig;
  SimulatedCamera camera;
  std::vector<ImageF32> irradiance;
  std::vector<Scene> scenes;
};

namespace {

ChessboardPattern Pattern(const ChessboardGrid& grid, double margin_mm) {
  return {grid.cols, grid.rows, grid.square_mm, margin_mm};
}

Scene MakeScene(const MirrorRig& rig, const RigidTransform& T_camera_mirror,
                SceneContents contents) {
  Scene scene;
  // Target 0 is always the transducer board (possibly far away when left
  // out), so that TrueCorners(0) means the same in every scene.
  const RigidTransform away(Eigen::Matrix3d::Identity(), {0, 0, -1e4});
  scene.AddTarget(Pattern(rig.transducer_board, rig.transducer_board_margin_mm),
                  contents.transducer_board ? rig.T_camera_transducerboard : away);
  if (contents.mirror_board) {
    scene.AddTarget(Pattern(rig.mirror_board, rig.mirror_board_margin_mm),
                    T_camera_mirror * rig.T_mirror_mirrorboard());
  }
  Mirror mirror;
  mirror.T_camera_mirror = T_camera_mirror;
  mirror.width_mm = rig.mirror_width_mm;
  mirror.height_mm = rig.mirror_height_mm;
  mirror.kind = rig.mirror.surface == MirrorSurface::kBackSilvered ? Mirror::BackSilvered
                                                                    : Mirror::FirstSurface;
  mirror.glass_thickness_mm = rig.mirror.glass_thickness_mm;
  mirror.refractive_index = rig.mirror.refractive_index;
  const MirrorRect& r = rig.reflective_region;
  mirror.reflective_region = Rect2{r.x_min, r.y_min, r.x_max, r.y_max};
  scene.AddMirror(mirror);
  return scene;
}

}  // namespace

MirrorBenchRenderer::MirrorBenchRenderer(const LensModel& lens, const MirrorRig& rig,
                                         BenchRenderSettings settings) {
  RenderOptions options;
  options.samples_per_axis = settings.samples_per_axis;
  options.blur_sigma_px = settings.blur_sigma_px;
  options.read_noise_sigma = settings.read_noise_grey;
  impl_ = std::make_unique<Impl>(Impl{rig, SimulatedCamera("mirror-bench", lens, options), {}, {}});
}

MirrorBenchRenderer::~MirrorBenchRenderer() = default;

void MirrorBenchRenderer::Render(const std::vector<RigidTransform>& mirror_poses,
                                 SceneContents contents) {
  for (const RigidTransform& T : mirror_poses) {
    impl_->scenes.push_back(MakeScene(impl_->rig, T, contents));
    impl_->camera.SetScene(impl_->scenes.back());
    impl_->irradiance.push_back(impl_->camera.RenderIrradiance());
  }
}

int MirrorBenchRenderer::size() const { return int(impl_->irradiance.size()); }

ImageU8 MirrorBenchRenderer::Image(int i, std::uint64_t seed) const {
  return impl_->camera.ApplySensor(impl_->irradiance[std::size_t(i)], seed);
}

std::vector<Eigen::Vector2d> MirrorBenchRenderer::TrueReflectedCorners(int i) const {
  impl_->camera.SetScene(impl_->scenes[std::size_t(i)]);
  const TrueCornerViews views = impl_->camera.TrueCorners(0);
  std::vector<Eigen::Vector2d> out;
  for (const CornerView& c : views.via_mirror.at(0)) out.push_back(c.pixel);
  return out;
}

}  // namespace calbench
