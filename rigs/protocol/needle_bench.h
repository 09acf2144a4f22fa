// The simulated needle bench the needle paper's accuracy protocols share
// (issue 15: stage-steps, grid, pivot): the camera on the transducer, the
// banded needle, how frames are rendered, and the tracker that measures
// them. The protocols put their own fixtures (grid plate, pivot divot,
// water bath) into the scene; this file knows only the camera and the
// needle.
//
// The bench file's section, beside "devices" and the protocols' sections:
//
//   "needle_camera": {
//     "camera": "needle-paper",          the TRUE lens: NeedlePaperCamera()
//                                        (1288 x 964, the needle paper's
//                                        Table 2, as fixtures/benches/
//                                        mirror-sim.json), or a camera-model
//                                        file (any ReadCameraModel format;
//                                        relative to the bench file)
//     "T_transducer_camera": [[4 x 4]],  the TRUE camera mount: the same as
//                                        mirror-sim.json, so the session's
//                                        cal-mirror document applies
//     "needle": {"diameter_mm": 1.3, "length_mm": 200, "first_band_mm": 10,
//                "band_width_mm": 10, "band_pitch_mm": 20, "num_bands": 9},
//                                        rigs/camera/scene.h Needle (each
//                                        member optional; these are the
//                                        defaults: 1 cm bands over 20 cm)
//     "render": {"samples_per_axis": 2, "blur_sigma_px": 0.6,
//                "read_noise_grey": 2.0, "electrons_per_grey": 4, "seed": 1,
//                "ray_lattice_step_px": 1},   (the twin's unprojection lattice:
//                                        coarser is cheaper to set up)
//     "clutter": {"distance_mm": 110, "size_mm": [160, 120], "shapes": 40,
//                 "seed": 1},            a cluttered plane normal to the
//                                        optical axis behind the scene
//                                        (optional; drapes, gloves)
//     "tracker": {"min_peak_distance_px": 100, "min_edge_points": 4,
//                 "max_reprojection_px": 2, "refine": false,
//                 "edge_sigma_px": 0.3}  the tracker's settings: the
//                                        extraction's peak distance (Table 1;
//                                        ~ a marking's length in px), the
//                                        fewest edges a frame needs (3 give
//                                        an exact fit, so a wrong edge goes
//                                        unseen; 4 over-determine it), the
//                                        largest reprojection RMS of a pose
//                                        taken as the needle's, the
//                                        reprojection refinement, and the
//                                        edge points' noise the error budget
//                                        propagates (px, 1 sigma)
//   }
//
// The tracker is the needle paper's (rigs/tracking): feature extraction on
// the rendered frame (libcal/needle/feature_extraction.h), the closed-form
// pose through the calibration documents loaded by LoadTrackerCalibration
// (calbench::tracker), the axis behind the surface. Its calibration is
// never the twin's truth: the caller gives the documents.
//
// Every loading error is a BenchError naming the file and the JSON path.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "libcal/camera/image.h"
#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"
#include "libcal/io/document_error.h"
#include "libcal/needle/feature_extraction.h"
#include "rigs/camera/scene.h"
#include "rigs/camera/simulated_camera.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/chain_run.h"
#include "rigs/protocol/protocol.h"
#include "rigs/tracking/needle_tracking.h"

namespace calbench::rigs {

struct NeedleClutter {
  double distance_mm = 110;  // along the optical axis
  Rect2 rect{-80, -60, 80, 60};
  int shapes = 40;
  std::uint64_t seed = 1;
};

struct NeedleTrackerSettings {
  NeedleExtractionOptions extraction;
  track_needle::TrackOptions track;  // markings from the needle design
  double edge_sigma_px = 0.3;        // stated edge-point noise (error budget)
  double max_reprojection_px = 2;    // a pose reprojecting worse is no needle (wrong edges)
};

struct NeedleCameraBench {
  std::string source;  // the bench file, for messages
  std::string camera;  // "needle-paper" or the camera-model file
  LensModel true_lens = NeedlePaperCamera();
  RigidTransform T_transducer_camera;  // truth
  Needle needle;                       // the design; tip, direction, lamp per pose
  RenderOptions render;
  std::optional<NeedleClutter> clutter;
  NeedleTrackerSettings tracker;

  // The needle with its tip at tip_camera pointing (tip to hub) along
  // direction_camera, lit so that the bare steel shows its highlight
  // beside the centreline (as NeedleThrough).
  Needle NeedleAt(const Eigen::Vector3d& tip_camera, const Eigen::Vector3d& direction_camera) const;
};

// Reads the "needle_camera" section of a parsed bench file (root: the
// file's top level, source: its path; a camera-model file is resolved
// relative to the file's folder). Throws BenchError naming the file and
// path (also when the section is missing).
NeedleCameraBench ReadNeedleCameraBench(const nlohmann::json& root, const std::string& source);

enum class NeedleAxisKind { kLinear, kRotary };
// The axis a needle protocol's section names at n: an axis of the bench's
// devices of that kind, and (simulated) one whose carriage the twin
// simulates (it needs the true position). Fails naming n, the axis and
// the bench's axes of that kind, to choose from.
std::string ReadBenchAxis(const Bench& bench, const JsonNode& n, NeedleAxisKind kind, bool simulated);

// A needle protocol's bench file: its devices (LoadBench, with the file's
// SHA-256 for resume), its "needle_camera" section, and the parsed JSON for
// the protocol's own section. Throws BenchError naming the file and path.
nlohmann::json LoadNeedleBenchFile(const std::filesystem::path& file, Bench* bench, NeedleCameraBench* camera);

// The twin: the bench's true lens rendering a scene. Static parts (the
// protocol's fixtures, the clutter) go into the scene the caller gives; the
// needle is added per frame.
class NeedleBenchCamera {
 public:
  explicit NeedleBenchCamera(const NeedleCameraBench& bench);

  struct Shot {
    ImageU8 image;
    std::optional<TrueNeedleView> needle;  // the truth of the needle in view
  };
  // Renders `fixtures` (+ the bench's clutter, + the needle if given) with
  // sensor noise keyed to `key` (the protocol step: a resumed run renders
  // the same frame).
  Shot Render(const Scene& fixtures, const std::optional<Needle>& needle, std::uint64_t key);

  const LensModel& lens() const { return camera_->model(); }

 private:
  const NeedleCameraBench& bench_;
  std::unique_ptr<SimulatedCamera> camera_;
};

// The tracker under test, loaded from the calibration documents.
class NeedleCameraTracker {
 public:
  // Loads calibrations.camera_intrinsics and camera_to_transducer through
  // LoadTrackerCalibration (and image_to_transducer when given). Throws
  // track_needle::CalibrationRefused naming the file (missing, wrong kind,
  // another camera, ...).
  NeedleCameraTracker(const ChainCalibrations& calibrations, NeedleTrackerSettings settings);

  // One frame: image size checked against the calibration (refused:
  // CalibrationRefused), extraction, pose, tip. found == false with the
  // reason for a frame without a needle, a degenerate pose, or a first
  // edge that is not the tip's bare-to-black one (the first band is out of
  // view: the tip would be a band off).
  track_needle::FrameResult Track(const std::string& frame, const ImageU8& image) const;

  // The tip and direction from given edge points and a lens (the error
  // budget's perturbed points and intrinsics); nullopt when no pose.
  struct Tip {
    Eigen::Vector3d tip, direction;
  };
  std::optional<Tip> TipFrom(const LensModel& lens, const std::vector<Eigen::Vector2d>& points) const;

  const track_needle::TrackerCalibration& calibration() const { return calibration_; }
  const NeedleTrackerSettings& settings() const { return settings_; }
  // The intrinsics' covariance (mrcal order) when the camera-model file has it.
  const std::optional<Eigen::MatrixXd>& intrinsics_covariance() const { return intrinsics_covariance_; }

 private:
  track_needle::TrackerCalibration calibration_;
  NeedleTrackerSettings settings_;
  std::optional<Eigen::MatrixXd> intrinsics_covariance_;
};

// A needle frame's direction as a full pose for the pivot protocol:
// T_camera_needle with z along the needle (tip to hub) and the origin at
// the tip; x, y completed deterministically (the needle's roll is not
// observed, and the tip on the axis does not depend on it).
RigidTransform NeedlePoseFromTip(const Eigen::Vector3d& tip, const Eigen::Vector3d& direction);

// ---- The run folder the needle protocols share (chain_run.h) ----
//
//   <run>/run.jsonl      the runner's log
//   <run>/chain-log.csv  the samples (chain::ChainLogCsv)
//   <run>/frames.json    every frame acquired, in step order: its step and
//                        tags, found or the reason it was skipped, the edge
//                        points and the tip; on the twin also its truth
//                        ("truth": true tip, ...). What resume and the error
//                        budget read.
// Both derived files are rewritten atomically after every frame, before
// the runner logs its sample.

std::filesystem::path NeedleChainLogFile(const std::filesystem::path& run_dir);
std::filesystem::path NeedleFramesFile(const std::filesystem::path& run_dir);

// Writes both files (the chain log once it has a sample); returns the log as read back from the CSV (so the
// live figures are those of the file, to the last bit), its source set to
// source.
chain::ChainLog WriteNeedleRunFiles(const std::filesystem::path& run_dir, const chain::ChainLog& log,
                                    const nlohmann::json& frames, const std::string& source);
// frames.json of a run folder ([] when there is none yet).
nlohmann::json ReadNeedleFrames(const std::filesystem::path& run_dir);

// A frame's JSON record: the tracker's result (edge points, tip, direction)
// under "tracked", or found false and the reason.
nlohmann::json TrackedJson(const track_needle::FrameResult& r);
std::vector<Eigen::Vector2d> EdgePointsOf(const nlohmann::json& frame);
Eigen::Vector3d Vec3Of(const nlohmann::json& a);
nlohmann::json Vec3Json(const Eigen::Vector3d& v);

// Starts (or, request.resume, continues) `protocol` into request.run_dir
// with `device` as the acquire steps' reference measurement (under its
// name()), on bench.devices. Refuses (ProtocolError) a start into a folder
// holding a run and a resume of one without. The device is removed from the
// set afterwards.
RunResult RunNeedleProtocol(const ChainRunRequest& request, Bench& bench, const Protocol& protocol,
                            std::shared_ptr<PositionReference> device);

// The acquire steps' device of a needle protocol: keeps frames.json's
// records (read back on resume) and runs the frame every needle protocol
// shares around what the protocol measures (Record). measure(k): refused
// unless active; step k's record {step, time_s} begun (the bench clock,
// continued across resumes) after dropping the records from k on (a frame
// of a process that died before the runner logged it is acquired again);
// Record; the record kept and the run files rewritten (frames.json, and
// the chain log ChainLogOf gives); then Record's progress line. Returns
// Record's value, the run log's sample "measured".
class NeedleFrameDevice : public PositionReference {
 public:
  double measure(uint64_t k) final;

 protected:
  // action: what the device does, for the message when it is not active.
  NeedleFrameDevice(std::string name, std::string action, const Protocol& protocol, const NeedleCameraBench& camera,
                    const NeedleCameraTracker& tracker, const ChainRunRequest& request, std::shared_ptr<Clock> clock);

  struct Measured {
    double value = 0;      // the run log's sample "measured"
    std::string progress;  // the progress line (empty: none)
  };
  // What acquire step k (tags: the step's) measures, into its record.
  virtual Measured Record(uint64_t k, const nlohmann::json& tags, nlohmann::json* record) = 0;
  // The chain log of the records (the samples so far).
  virtual chain::ChainLog ChainLogOf(const nlohmann::json& frames) const = 0;

  const Protocol& protocol_;
  const NeedleCameraTracker& tracker_;
  const ChainRunRequest& request_;
  NeedleBenchCamera twin_;
  nlohmann::json frames_;  // the records, in step order

 private:
  std::string action_;
  std::shared_ptr<Clock> clock_;
  double time_offset_ = 0;
};

// A progress line's account of a tracked frame: "N edges, tip x y z mm",
// or "skipped: " and the reason.
std::string DescribeTracked(const track_needle::FrameResult& r);

// "what (step k): reason" for a frame whose needle was not found, joined
// with "; " to the chain log's condition.skipped.
void NoteSkipped(const nlohmann::json& frame, const std::string& what, std::string* skipped);


// Parameters: the bench section's "acquisition" object with the request's
// overrides applied, each key one of defaults' (else a BenchError /
// std::invalid_argument naming it).
nlohmann::json MergeParameters(const nlohmann::json& defaults, const std::optional<JsonNode>& acquisition,
                               const nlohmann::json& overrides, const std::string& protocol);

}  // namespace calbench::rigs
