// The needle paper's water-bath accuracy test (issue 15, `stage-steps`): a
// linear stage steps the needle 2 mm laterally through the ultrasound image
// plane at ~10 and ~20 mm depth (26 points); at each point the camera on
// the transducer tracks the needle (the needle tracker of rigs/tracking,
// through the camera, camera-to-transducer and image-to-transducer
// documents) and the B-mode image is segmented for the needle's echo
// (libcal/ultrasound/point_segmentation.h); the error is the distance
// between the tracked needle's intersection with the image plane and the
// segmented point (the paper: 0.94 +- 0.46 mm).
//
// The bench file (fixtures/benches/stage-steps-sim.json) holds the stages
// under "devices", the camera and needle under "needle_camera"
// (rigs/protocol/needle_bench.h) and
//
//   "stage_steps": {
//     "lateral_stage": "lateral_stage", "depth_stage": "depth_stage",
//                                     linear axes of "devices"
//     "reference_positions": {"lateral": 50, "depth": 50},
//     "lateral_direction": [1, 0, 0], "depth_direction": [0, 1, 0],
//                                     each stage translates the needle by
//                                     (position - reference) along its
//                                     direction (transducer frame = bath frame)
//     "needle": {"tip": [3], "direction": [3],   the TRUE needle (tip to hub,
//                                     transducer frame) at the references
//                "echo": {"reflection", "reflectors_per_mm", "seed"}},
//     "probe", "scanner", "medium":   the B-mode twin (as the wedge bench;
//                                     the same probe, so cal-wedge's document
//                                     applies)
//     "segmentation": {"smoothing_mm", "min_contrast_grey",
//                      "sigma_mm": [u, v]},  the segmentation's settings and
//                                     its noise for the error budget (1 sigma
//                                     per image axis, measured on the twin)
//     "acquisition": {"lateral_positions": 13, "lateral_step_mm": 2,
//                     "lateral_first": 38, "depths": [50, 60], "speed": 0,
//                     "dwell_s": 0.2},  the default parameters
//                                     (ChainRunRequest::parameters override)
//     "sim": {"echo_missing_at": [i], "camera_blocked_at": [i]}
//                                     faults by sample index: no echo in
//                                     the B-mode frame (an air bubble), the
//                                     camera's view blocked (a hand)
//   }
//
// The run folder (chain_run.h; needle_bench.h's, shared by the needle
// protocols), beside run.jsonl and chain-log.csv:
//   frames/bmode-NNN.png, frames/camera-NNN.png  the images of sample NNN
//   frames.json   every sample in step order: stage positions, the
//                 tracker's result (edge points, needle line in the image
//                 frame, intersection) and the segmentation (pixel, mm), or
//                 the reason it was refused; on the twin its "truth" (the
//                 true crossing, the true errors). Written atomically with
//                 chain-log.csv after every sample, before the run log
//                 records it; what resume and the error budget read.
// A refused sample (the camera does not find the needle or too few edges,
// edges that do not fit the needle, an axis parallel to the image plane, no
// echo in the B-mode frame) is named in frames.json and the run's message
// and left out of the chain log; the run goes on (fewer than 3 complete
// samples: failed). A stage that stops
// answering ends the run (failed, naming the stage), keeping every sample.
// The run log's sample "measured" is the sample's error in mm (-1: refused).
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "rigs/protocol/chain_run.h"

namespace calbench::rigs {

struct StageStepsParams {
  int lateral_positions = 13;
  double lateral_step_mm = 2;
  double lateral_first = 38;           // lateral stage position of the first point
  std::vector<double> depths{50, 60};  // depth stage positions, one series each
  double speed = 0;                    // 0: the axes' maximum
  double dwell_s = 0.2;
};
nlohmann::json ToJson(const StageStepsParams& p);
// Throws std::invalid_argument naming the field.
StageStepsParams StageStepsParamsFromJson(const nlohmann::json& j);

// Runs (or resumes) the test on the bench file's devices. Throws BenchError
// (a bad bench file), track_needle::CalibrationRefused (a missing or
// mismatched calibration document; the image-to-transducer one is needed),
// ProtocolError (a start into a folder holding a run, points outside the
// stages' soft limits) before anything moves; a device failure during the
// run returns status failed with the reason. budget: the predicted error
// from the documents' covariances, the edge-point and the segmentation
// noise, beside the measured RMS; truth: per sample the true crossing and
// errors, and their RMS.
ChainRunResult RunStageStepsProtocol(const ChainRunRequest& request);

}  // namespace calbench::rigs
