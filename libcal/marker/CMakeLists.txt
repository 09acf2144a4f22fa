# cal_marker: passive echogenic marker shapes (Stoll, Ren, Dupont 2012):
# the shape model and its fixtures, the design analysis, the theta/t solve and the shape calibration.
calbench_module(cal_marker
  SOURCES marker_shape.cc design_analysis.cc pose_solve.cc shape_calibration.cc shape_calibration_document.cc
    ridge_recording.cc pose_filter.cc
  DEPS cal_io Eigen3::Eigen)
# The marker tracker's shaft segmentation and ridge detection in 3-D volumes (issue 13).
target_sources(cal_marker PRIVATE shaft_segmentation.cc ridge_detection.cc)
target_link_libraries(cal_marker PUBLIC cal_geometry cal_ultrasound PRIVATE fmt::fmt)
# The marker tracker: segmentation, detection, solve and the pose filter per volume (issue 13).
target_sources(cal_marker PRIVATE marker_tracker.cc)
# Shape calibration from volumes: a turn's volumes tracked into ridge frames (issue 13).
target_sources(cal_marker PRIVATE turn_tracking.cc)
# Marker calibration recorded as volumes: the location manifests and their tracking (issue 13).
target_sources(cal_marker PRIVATE volume_recording.cc)
