calbench_module(cal_camera
  SOURCES lens_model.cc opencv_api.cc image_header.cc apriltag_api.cc tag_corners.cc detection.cc saddle_refinement.cc
  DEPS cal_geometry mrcal::mrcal opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d PkgConfig::APRILTAG)
