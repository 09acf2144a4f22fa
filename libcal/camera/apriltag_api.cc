#include "libcal/camera/apriltag_api.h"

#include <memory>

extern "C" {
#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
}

namespace calbench {
namespace {

// Owns the detector and family so that every early return frees them.
struct Detector {
  apriltag_family_t* family = tag36h11_create();
  apriltag_detector_t* detector = apriltag_detector_create();
  Detector() { apriltag_detector_add_family(detector, family); }
  ~Detector() {
    apriltag_detector_destroy(detector);
    tag36h11_destroy(family);
  }
  Detector(const Detector&) = delete;
  Detector& operator=(const Detector&) = delete;
};

}  // namespace

std::vector<AprilTagDetection> DetectTag36h11(const ImageU8& image,
                                              const AprilTagOptions& options) {
  std::vector<AprilTagDetection> out;
  if (image.empty()) return out;
  Detector d;
  d.detector->quad_decimate = float(options.quad_decimate);
  d.detector->nthreads = options.threads;
  d.detector->refine_edges = true;
  // The library takes a non-const buffer but only reads it.
  image_u8_t im{image.width, image.height, image.width,
                const_cast<std::uint8_t*>(image.pixels.data())};
  zarray_t* detections = apriltag_detector_detect(d.detector, &im);
  for (int i = 0; i < zarray_size(detections); ++i) {
    apriltag_detection_t* det = nullptr;
    zarray_get(detections, i, &det);
    if (det->hamming > options.max_hamming) continue;
    AprilTagDetection t;
    t.id = det->id;
    t.hamming = det->hamming;
    t.decision_margin = det->decision_margin;
    // libapriltag puts pixel centres at +0.5 (pixel i covers [i, i + 1]);
    // calbench (mrcal, OpenCV) at integers.
    for (int k = 0; k < 4; ++k) {
      t.corners[std::size_t(k)] = {det->p[k][0] - 0.5, det->p[k][1] - 0.5};
    }
    out.push_back(t);
  }
  apriltag_detections_destroy(detections);
  return out;
}

}  // namespace calbench
