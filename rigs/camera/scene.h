// A scene for the simulated camera: planar textured calibration targets
// (chessboards, Kalibr AprilGrids) and planar mirrors, all posed in the
// camera frame by T_camera_object (mm, radians).
//
// Every object is a rectangle on the z = 0 plane of its own frame. Target
// textures are printed on both faces (a board seen from behind shows its
// print mirrored, as through thin paper); mirrors reflect only towards +z.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <variant>
#include <vector>

#include "libcal/geometry/fit.h"
#include "libcal/geometry/rigid_transform.h"

namespace calbench {

// Axis-aligned rectangle in an object's own frame (mm).
struct Rect2 {
  double x_min = 0, y_min = 0, x_max = 0, y_max = 0;
  bool Contains(double x, double y) const {
    return x >= x_min && x <= x_max && y >= y_min && y <= y_max;
  }
  bool Overlaps(const Rect2& o) const {
    return x_min < o.x_max && o.x_min < x_max && y_min < o.y_max && o.y_min < y_max;
  }
};

// Chessboard with inner_cols x inner_rows inner corners, i.e. (inner_cols+1)
// x (inner_rows+1) squares, with a white margin around the squares. Board
// frame (mrcal's calibration object, OpenCV's object points): origin at the
// first inner corner, x along columns, y along rows, z = 0 on the surface;
// inner corner (c, r) is at (c*square, r*square, 0) and has index
// r*inner_cols + c. The square touching the board's (-x, -y) corner is black.
struct ChessboardPattern {
  int inner_cols = 10;
  int inner_rows = 7;
  double square_mm = 30;
  double margin_mm = 30;  // white border outside the outer squares
};

// Kalibr's aprilgrid: tag_cols x tag_rows tag36h11 tags of edge tag_size_mm
// (outer edge of the black border, 8 cells), gaps tag_spacing_ratio *
// tag_size_mm between tags. Frame as Kalibr: origin at the bottom-left
// corner of tag first_id, x to the right, y up (as the printed grid is
// viewed from its front, +z), tag ids increasing along x then along y. Tag
// i = first_id + tc + tr*tag_cols occupies [x0, x0+s] x [y0, y0+s] with
// x0 = tc*(1+spacing)*s, y0 = tr*(1+spacing)*s, printed upright in that
// frame. Corner k of tag i (libapriltag and Kalibr order: bottom-left,
// bottom-right, top-right, top-left) has corner id 4*(i-first_id)+k.
struct AprilGridPattern {
  int tag_cols = 6;
  int tag_rows = 6;
  double tag_size_mm = 30;
  double tag_spacing_ratio = 0.3;
  int first_id = 0;
  // White quiet zone outside the outer tags; < 0 = one gap width (Kalibr's
  // printed targets), which leaves >= 2 white cells around every tag.
  double margin_mm = -1;
  // Kalibr's PDF also prints small black squares in the gap crossings.
  bool corner_squares = false;
};

using TargetPattern = std::variant<ChessboardPattern, AprilGridPattern>;

// Number of corners and their object-frame coordinates, in corner-id order.
std::vector<Eigen::Vector3d> CornerPoints(const ChessboardPattern& p);
std::vector<Eigen::Vector3d> CornerPoints(const AprilGridPattern& p);
std::vector<Eigen::Vector3d> CornerPoints(const TargetPattern& p);

// The printed area (squares/tags and margin) in the object frame.
Rect2 Extent(const ChessboardPattern& p);
Rect2 Extent(const AprilGridPattern& p);
Rect2 Extent(const TargetPattern& p);

// Print colour at object-frame (x, y): true = black. Analytic (no texture
// images): squares from floor(x/square), tag cells from the tag36h11 codes.
// Points outside Extent() are white.
bool IsBlack(const ChessboardPattern& p, double x, double y);
bool IsBlack(const AprilGridPattern& p, double x, double y);

// A calibration target in the scene.
struct SceneTarget {
  TargetPattern pattern;
  RigidTransform T_camera_object;
};

// A planar mirror. Frame: the front glass surface is z = 0, the reflecting
// side faces +z (towards the camera); the glass spans
// [-width/2, width/2] x [-height/2, height/2]. A back-silvered mirror has
// its silver at z = -glass_thickness_mm behind glass of refractive_index.
// Rays whose front-surface hit lies inside reflective_region (default: the
// whole glass) are reflected; the rest of the glass (e.g. where a board is
// glued on the needle paper's mirror) is a matte surround.
struct Mirror {
  enum Kind { FirstSurface, BackSilvered };
  RigidTransform T_camera_mirror;
  double width_mm = 100;
  double height_mm = 100;
  Kind kind = FirstSurface;
  double glass_thickness_mm = 2;
  double refractive_index = 1.52;
  // Fraction of light reflected at the uncoated front glass of a
  // back-silvered mirror: a faint ghost image (~0.04 for real glass).
  double front_reflectance = 0;
  std::optional<Rect2> reflective_region;  // in the mirror frame
  double surround_albedo = 0.35;           // non-reflective glass and the back

  Rect2 GlassRect() const { return {-width_mm / 2, -height_mm / 2, width_mm / 2, height_mm / 2}; }
  Rect2 ReflectiveRect() const { return reflective_region.value_or(GlassRect()); }
};

// A straight metal needle (the needle paper's epidural needle): an open
// cylinder from tip_camera along direction_camera (unit, tip towards the
// hub), painted with black bands. Band k (k = 0 .. num_bands-1) covers
// axial positions [first_band_mm + k * band_pitch_mm, ... + band_width_mm]
// from the tip; with the defaults (10 mm black, 10 mm bare, alternating)
// every band edge is 1 cm from the next, the paper's d_i = 1 cm. Shading:
// Lambert plus a Phong highlight on the bare metal, lit from
// light_direction_camera (towards the light), so the bare steel shows a
// bright stripe beside the centreline as in the paper's photographs.
struct Needle {
  Eigen::Vector3d tip_camera = Eigen::Vector3d(0, 0, 40);
  Eigen::Vector3d direction_camera = Eigen::Vector3d::UnitX();
  double length_mm = 200;
  double diameter_mm = 1.3;
  double first_band_mm = 10;
  double band_width_mm = 10;
  double band_pitch_mm = 20;
  int num_bands = 9;
  double metal_albedo = 0.45;  // diffuse part of the bare steel
  double band_albedo = 0.05;   // black paint
  double ambient = 0.35;       // fraction of light reaching every surface
  double specular = 0.9;       // Phong highlight peak (albedo units) on bare steel
  double shininess = 30;
  Eigen::Vector3d light_direction_camera = Eigen::Vector3d(-0.4, -0.6, -1).normalized();

  double radius_mm() const { return 0.5 * diameter_mm; }
  // Axial positions (mm from the tip) of every band edge on the needle,
  // ascending; consecutive edges alternate bare-to-black and black-to-bare.
  std::vector<double> EdgePositionsMm() const;
  bool IsBlackAt(double axial_mm) const;
  // The axis from the tip (point) along the needle (direction).
  Line3 Axis() const { return {tip_camera, direction_camera}; }
};

// A needle whose axis passes through point_camera, at angle_to_axis (rad)
// from the camera's optical axis (pi/2: parallel to the image plane),
// azimuth (rad) turning the needle about the optical axis (0: the needle
// runs towards +x in the image, the tip on the -x side), with its tip
// tip_to_point_mm before point_camera. The paper's poses: depth
// (point_camera.z()) 10-50 mm, needle-to-optical-axis 40-90 degrees, yaw
// +-30 degrees. The lamp is placed so that the bare steel shows its
// highlight (the view mirrored in the plane normal to the needle, turned
// 25 degrees about it: the stripe runs beside the centreline). Other fields
// as default.
Needle NeedleThrough(const Eigen::Vector3d& point_camera, double angle_to_axis, double azimuth,
                     double tip_to_point_mm);

// One flat shape printed on a clutter plane (object frame, mm).
struct ClutterShape {
  enum Kind { Disc, Box, Stroke };
  Kind kind = Disc;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  Eigen::Vector2d half_size = Eigen::Vector2d(5, 5);  // disc: x = radius; stroke: length/2, width/2
  double angle = 0;                                   // box and stroke orientation (rad)
  double albedo = 0.5;
  bool Contains(const Eigen::Vector2d& p) const;
};

// A cluttered background: a plane (z = 0 of its frame, spanning rect) with a
// smooth sinusoidal texture and shapes painted over it, the last shape on
// top. The needle paper's scenes show drapes, gloves and instruments
// behind the needle; this gives Canny and Hough straight and curved
// distractor edges of every contrast.
struct ClutterPlane {
  RigidTransform T_camera_plane;
  Rect2 rect{-200, -200, 200, 200};
  double base_albedo = 0.45;
  // Texture: base + sum_k amplitude_k * sin(frequency_k . p + phase_k).
  std::vector<Eigen::Vector2d> texture_frequency;  // rad / mm
  std::vector<double> texture_amplitude;
  std::vector<double> texture_phase;
  std::vector<ClutterShape> shapes;

  double AlbedoAt(double x, double y) const;  // clamped to [0.02, 0.98]
};

// A random clutter plane at T_camera_plane: num_shapes discs, boxes and
// long strokes of random albedo spread over rect, over a texture of four
// random sinusoids. Deterministic in seed.
ClutterPlane RandomClutterPlane(const RigidTransform& T_camera_plane, const Rect2& rect,
                                int num_shapes, std::uint64_t seed);

// What the camera looks at. Object indices are positions in targets /
// mirrors / needles / clutter.
struct Scene {
  std::vector<SceneTarget> targets;
  std::vector<Mirror> mirrors;
  std::vector<Needle> needles;
  std::vector<ClutterPlane> clutter;
  double background_albedo = 0.3;  // rays that hit nothing

  int AddTarget(const TargetPattern& pattern, const RigidTransform& T_camera_object);
  int AddMirror(const Mirror& mirror);
  int AddNeedle(const Needle& needle);
  int AddClutter(const ClutterPlane& plane);
};

// Pose of a chessboard glued flat on a mirror's front (the needle paper's
// mirror carries a 6x8-square 5 mm board beside its reflective area): board
// x along mirror x, board y along mirror -y, board z into the glass (the
// camera sees the print from the board's -z side, as a free-standing
// board); the print lies at z = +board_thickness_mm of the mirror frame and
// its mirror-frame bounding box starts at extent_origin (mm). Add it to the
// scene as a normal target.
RigidTransform BoardOnMirror(const Mirror& mirror, const ChessboardPattern& board,
                             const Eigen::Vector2d& extent_origin, double board_thickness_mm);

// Throws std::invalid_argument if a target mounted on a mirror (parallel
// and within 20 mm of its front) overlaps the mirror's reflective region,
// or if a mirror's reflective region leaves its glass, or a needle has a
// non-positive diameter or length or a direction that is not unit. SetScene
// calls it.
void ValidateScene(const Scene& scene);

// Where a mirror shows a point. For a first-surface mirror the virtual
// point is the reflection across z = 0. A back-silvered mirror displaces the
// reflected ray as a plain mirror at the angle-dependent depth
// delta(theta) = t cos(theta) / sqrt(n^2 - sin^2(theta)) would (exact per
// ray: the slab shifts the ray by 2 t tan(theta') laterally); solved by
// fixed-point iteration on theta. All in the camera frame; the camera
// centre is the origin.
struct MirrorImage {
  Eigen::Vector3d virtual_point;  // project this to get the image of the point
  Eigen::Vector3d front_hit;      // where the viewing ray meets z = 0 (camera frame)
  Eigen::Vector3d exit_point;     // where the reflected ray leaves z = 0 (= front_hit first-surface)
  bool valid = false;  // point and camera on the reflecting side, front_hit in the region
};
MirrorImage ImageInMirror(const Mirror& mirror, const Eigen::Vector3d& p_camera);

}  // namespace calbench
