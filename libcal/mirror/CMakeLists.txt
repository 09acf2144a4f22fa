# cal_mirror: mirror-based camera-to-transducer-board calibration (issue 5):
# refraction-aware mirror optics, board labelling, the closed-form
# per-image solution, the joint Ceres refinement and operator guidance.
calbench_module(cal_mirror
  SOURCES mirror_optics.cc board_labelling.cc cost_functions.cc closed_form.cc refinement.cc
          guidance.cc detection.cc simulation.cc
  DEPS cal_geometry cal_camera Ceres::ceres)
