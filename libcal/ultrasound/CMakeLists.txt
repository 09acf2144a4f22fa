# cal_ultrasound: ultrasound image-to-transducer calibration (issue 11): the
# multi-wedge phantom model and reader, face segmentation and the absolute,
# differential and joint (Ceres) solvers.
calbench_module(cal_ultrasound
  SOURCES phantom.cc face_segmentation.cc wedge_solver.cc volume.cc
  DEPS cal_geometry cal_io Ceres::ceres)

# The needle's point in a B-mode image (issue 15, stage-steps test).
calbench_module(cal_ultrasound_point SOURCES point_segmentation.cc DEPS cal_camera)
