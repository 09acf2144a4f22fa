foreach(t phantom face_segmentation wedge_solver volume)
  calbench_test(ultrasound_${t}_test SOURCES ${t}_test.cc DEPS cal_ultrasound)
endforeach()
# The acceptance of issue 11 on the B-mode twin: libcal's segmentation and
# solvers on frames the rig's twin renders.
calbench_test(ultrasound_wedge_twin_acceptance_test SOURCES wedge_twin_acceptance_test.cc
              DEPS cal_ultrasound rigs_ultrasound)
# The needle point segmentation on the B-mode twin's needle echo (issue 15).
calbench_test(ultrasound_point_segmentation_test SOURCES point_segmentation_test.cc
              DEPS cal_ultrasound_point rigs_ultrasound)
