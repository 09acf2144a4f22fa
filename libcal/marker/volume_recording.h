// Marker shape calibration recorded as volumes (issue 13, point 5): the
// 3-D ultrasound volumes imaged at one calibration (or held-out) location
// while the marker turns, with the roll axis' readings and what is needed to
// interpret them. The marker bench writes this (rigs/protocol/
// marker_protocol.h, keep_volumes), and it is the form a real 3-D probe
// recording is converted into (README: "Recording volumes"); `cal-marker
// calibrate --volumes DIR` reads a folder of such locations and turns each
// into ridge frames with the marker tracker (turn_tracking.h: TrackTurn).
//
// A location is a folder (`<set>-NN`, e.g. calibration-03) holding one
// MetaImage volume per frame (libcal/io/metaimage.h; .mha or .mhd + .raw,
// any element type, compressed or not) and `manifest.json`:
//
//   {"kind": "marker-volume-location", "version": 1,
//    "units": {"length": "mm", "angle": "rad", "phi": "deg", "time": "s"},
//    "set": "calibration" | "validation", "index": 3,
//    "location": {"x_mm": -15, "z_mm": 35, "phi_deg": 30},
//    "shape": "stoll2012-example2", "ridges": 3, "ridge_noise_mm": 0.15,
//    "probe": {"id": "x4-volume", "apex_im": [0, 0, 0]},
//    "volume": {"size": [80, 48, 96], "spacing": [0.301, 0.386, 0.314],
//               "origin_im": [x, y, z]},
//    "instrument": {"tip_direction_im": [0, 0.87, 0.5], "shaft_radius_mm": 1.5},
//    "tracking": {"surface_radius_mm": 1.5, "min_ridge_height_mm": 0.15, "max_residual_mm": 0.4,
//                 "prior_sigma_mm": 2, "prior_margin_mm": 5, "seed": 0},
//    "frames": [{"file": "frame-000.mha", "theta_rad": 0.1, "t_mm": 0, "time_s": 0}, ...]}
//
// location: where the shaft crosses the image plane y = 0 and its pitch
// (shape_calibration.h's MarkerLocation, rigs/marker/shaft_placement.h).
// probe.apex_im: the centre of the probe face in the volumes' frame (frame
// A's y_A points to it). volume: the grid every frame must have (voxel 0's
// centre at origin_im; the MetaImage Offset). instrument.tip_direction_im:
// the shaft's direction toward the tip (orients z_A; the holder knows it);
// shaft_radius_mm: the steel's radius. tracking is optional (these are
// the defaults): surface_radius_mm the surface whose echo refines the axis
// (ridge_detection.h; default the shaft's radius), min_ridge_height_mm and
// max_residual_mm as the tracker's, prior_sigma_mm the prior on the ridges
// (the design's mean positions from the y = 0 crossing; null: none), seed
// the segmentation's subsample seed. frames: in
// recording order, theta_rad the roll axis' reading, unwrapped (>= 1 full
// turn at a calibration location), t_mm the shaft displacement relative to
// the location (0 turning in place), time_s increasing.
//
// libcal: no printing, no global state.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/io/atomic_file.h"
#include "libcal/marker/marker_shape.h"
#include "libcal/marker/pose_solve.h"
#include "libcal/marker/shape_calibration.h"
#include "libcal/marker/turn_tracking.h"
#include "libcal/ultrasound/volume.h"

namespace calbench {

inline constexpr int kVolumeRecordingVersion = 1;
inline constexpr const char* kVolumeManifestName = "manifest.json";

struct VolumeRecordingFrame {
  std::string file;   // relative to the location's folder
  double theta = 0;   // the roll axis' reading (rad, unwrapped)
  double t = 0;       // shaft displacement relative to the location (mm)
  double time_s = 0;  // increasing
};

// The tracker's settings for a recording (what the bench measured with).
struct VolumeRecordingTracking {
  // The surface whose echo the axis is refined to (ridge_detection.h);
  // nullopt: the shaft's radius (the steel's echo dominates the sleeve's).
  std::optional<double> surface_radius_mm;
  double min_ridge_height_mm = 0.15;
  double max_residual_mm = 0.4;
  // The initial ridge prediction: the design's mean positions over the turn
  // from the y = 0 crossing (the bench's placement), with this sigma and
  // search margin; nullopt: none.
  std::optional<double> prior_sigma_mm = 2.0;
  double prior_margin_mm = 5;
  // The segmentation's random subsample seed (frame k uses seed + k).
  std::uint64_t seed = 0;
};

struct VolumeLocationManifest {
  std::string set = "calibration";  // "calibration" or "validation"
  int index = 0;
  MarkerLocation where;             // x, z mm; phi rad (phi_deg in the file)
  std::string shape_id;             // the nominal shape's fixture id
  int ridges = 0;
  double ridge_noise_mm = 0;        // stated ridge noise (0: not stated)
  std::string probe_id;
  Eigen::Vector3d apex_im = Eigen::Vector3d::Zero();
  std::array<int, 3> size{0, 0, 0};
  Eigen::Vector3d spacing = Eigen::Vector3d::Ones();
  Eigen::Vector3d origin_im = Eigen::Vector3d::Zero();
  Eigen::Vector3d tip_direction_im = Eigen::Vector3d::UnitZ();  // unit
  double shaft_radius_mm = 1.5;
  VolumeRecordingTracking tracking;
  std::vector<VolumeRecordingFrame> frames;
};

// "calibration-03": the location's folder name.
std::string VolumeLocationFolder(const std::string& set, int index);
// "frame-007.mha".
std::string VolumeFrameFile(int frame);

nlohmann::json VolumeManifestToJson(const VolumeLocationManifest& manifest);
// Checks every field; throws DocumentError naming source and the JSON Pointer.
VolumeLocationManifest VolumeManifestFromJson(const nlohmann::json& json, const std::string& source);
// <dir>/manifest.json; DocumentError naming the file.
VolumeLocationManifest ReadVolumeManifest(const std::filesystem::path& location_dir);
WriteResult WriteVolumeManifest(const std::filesystem::path& location_dir, const VolumeLocationManifest& manifest,
                                const WriteOptions& options = {});

// A folder of locations that cannot be used as a whole (what() names it).
class VolumeRecordingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
// The location folders under dir (subfolders holding a manifest.json),
// sorted by name. Throws VolumeRecordingError when dir is not a folder or
// holds none.
std::vector<std::filesystem::path> ListVolumeLocations(const std::filesystem::path& dir);

// Frame k's volume, checked against the manifest's grid (size; spacing and
// origin within 1e-4 relative / 1e-3 mm, what a MetaImage header's digits
// carry). Throws VolumeError naming the file and what differs.
Volume ReadRecordedVolume(const VolumeLocationManifest& manifest, const std::filesystem::path& location_dir,
                          std::size_t frame);
// Throws VolumeError naming source when `volume` is not on the manifest's grid.
void CheckRecordedGeometry(const VolumeLocationManifest& manifest, const Volume& volume, const std::string& source);

// The tracking of a recorded location: the manifest's geometry and settings
// (tip direction, shaft radius, ridge height, residual, the prior from the
// nominal shape), the frames' readings. One function for the bench's live
// run and the recording read back, so both give the same ridge frames.
TurnTrackingOptions RecordedTrackingOptions(const VolumeLocationManifest& manifest, const MarkerShape& nominal);
TurnTrack TrackRecordedLocation(const PoseSolver& solver, const VolumeLocationManifest& manifest,
                                const TurnVolumeReader& read_volume);

// The fewest frames any ridge is found in (the shape calibration takes
// ridges one by one).
int TrackedFrames(const TurnTrack& track);
// Why a tracked location cannot enter the calibration ("" when it can): a
// calibration location needs every ridge in at least min_ridge_samples
// frames (ShapeCalibrationOptions), a held-out one in one. Names the counts
// per frame status and the first unusable volume file.
std::string TrackedLocationProblem(const TurnTrack& track, const VolumeLocationManifest& manifest,
                                   int min_ridge_samples);

}  // namespace calbench
