#include "apps/cal-wedge/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "apps/common/app.h"
#include "libcal/report/figures.h"

namespace calbench::wedge {
namespace {

using app::Num;

Eigen::Isometry3d Iso(const RigidTransform& T) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = T.rotation();
  out.translation() = T.translation();
  return out;
}

report::SceneSpec Scene(const Phantom& phantom, const Frame& frame, const Calibration& calibration) {
  const UltrasoundCalibration& c = calibration.refinement.calibration;
  report::SceneSpec scene;
  scene.title = "probe (transducer frame), image plane and phantom faces, " + frame.name;
  scene.frames.push_back({"transducer", Eigen::Isometry3d::Identity(), 10});
  scene.frames.push_back({"image", Iso(c.T_transducer_image), 10});
  scene.rectangles.push_back({"image plane", Iso(c.T_transducer_image), c.scale_u_mm * (frame.image.width - 1),
                              c.scale_v_mm * (frame.image.height - 1), std::nullopt, 0.4});
  for (const PhantomFace& f : phantom.faces) {
    report::SceneLines outline{f.name, {}, std::nullopt, 2};
    for (size_t i = 0; i < f.polygon.size(); ++i)
      outline.segments.push_back({frame.T_transducer_phantom * f.polygon[i],
                                  frame.T_transducer_phantom * f.polygon[(i + 1) % f.polygon.size()]});
    scene.lines.push_back(outline);
  }
  scene.view_direction = {1, 0.5, 0.6};
  return scene;
}

report::HeatMapSpec FaceLinesFigure(const Frame& frame, const FaceSegmentation& segmentation) {
  report::HeatMapSpec spec;
  spec.title = frame.name + ": B-mode image and the fitted face lines";
  spec.x = {"u (px)", std::nullopt, std::nullopt, false};
  spec.y = {"v (px, depth)", std::nullopt, std::nullopt, true};
  const ImageU8& image = frame.image;
  spec.grid = {image.width, image.height, -0.5, image.width - 0.5, -0.5, image.height - 0.5, {}};
  spec.grid.values.assign(image.pixels.begin(), image.pixels.end());
  spec.value_label = "echo (grey level)";
  spec.value_min = 0;
  spec.value_max = 255;
  spec.grey = true;
  for (const SegmentedFace& f : segmentation.faces) {
    if (f.points.empty()) continue;
    double u_min = f.points.front().x(), u_max = u_min;
    for (const Eigen::Vector2d& p : f.points) u_min = std::min(u_min, p.x()), u_max = std::max(u_max, p.x());
    spec.overlays.push_back({f.name + " (" + std::to_string(f.points.size()) + " echoes)",
                             {{u_min, f.line(u_min)}, {u_max, f.line(u_max)}}, false, std::nullopt, 2.5f});
  }
  spec.size = {std::min(1400, image.width + 300), std::min(1100, image.height + 160)};
  return spec;
}

}  // namespace

report::ReportWritten WriteWedgeReport(const std::filesystem::path& dir, const Phantom& phantom, const Run& run,
                                       const std::vector<FrameSegmentation>& segmentations,
                                       const Calibration& calibration, bool force) {
  const WedgeRefinement& r = calibration.refinement;
  report::HtmlReport page("Ultrasound image-to-transducer calibration (multi-wedge phantom " + phantom.id + ")");
  page.AddSection("Result");
  const Eigen::Vector3d t = r.calibration.T_transducer_image.translation();
  page.AddParagraph("T_transducer_image translation (" + Num(t.x()) + ", " + Num(t.y()) + ", " + Num(t.z()) +
                    ") mm; pixel spacing " + Num(r.calibration.scale_u_mm, 5) + " x " +
                    Num(r.calibration.scale_v_mm, 5) + " mm; speed of sound " +
                    (calibration.scales == ScaleModel::kSpeedOfSound ? "estimated " + Num(r.speed_of_sound_m_s, 1)
                                                                    : "assumed " + Num(run.assumed_speed_of_sound, 1)) +
                    " m/s; RMS point-to-face " + Num(r.rms_point_to_face_mm) + " mm over " +
                    std::to_string(segmentations.size()) + " frames.");
  report::Table faces{"Residuals per face (signed point-to-face distance, mm)", {"face", "points", "RMS", "mean"}, {}};
  for (const FaceResidualStats& f : r.faces)
    faces.rows.push_back({f.name, std::to_string(f.count), Num(f.rms_mm), Num(f.mean_mm)});
  page.AddTable(faces);
  const Frame* shown = nullptr;
  const FrameSegmentation* shown_seg = nullptr;
  for (const FrameSegmentation& s : segmentations) {
    if (!s.segmentation.ok) continue;
    for (const Frame& f : run.frames)
      if (f.name == s.frame) shown = &f, shown_seg = &s;
    break;
  }
  if (shown) {
    page.AddSection("B-mode image with the fitted face lines");
    const report::HeatMapSpec faces = FaceLinesFigure(*shown, shown_seg->segmentation);
    page.AddFigure("bmode_faces.png", shown->name + ": the fitted face lines over the B-mode image, one colour per face",
                   [faces](const std::filesystem::path& png) { report::WriteHeatMapPng(png, faces); });
    page.AddSection("Scene");
    const report::SceneSpec scene = Scene(phantom, *shown, calibration);
    page.AddFigure("scene.png", "probe, calibrated image plane and phantom faces (transducer frame, mm)",
                   [scene](const std::filesystem::path& png) { report::WriteScenePng(png, scene); });
  }
  return page.Write(dir, {.force = force});
}

}  // namespace calbench::wedge
