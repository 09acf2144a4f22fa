foreach(t bmode_twin volume_twin)
  calbench_test(rigs_ultrasound_${t}_test SOURCES ${t}_test.cc DEPS rigs_ultrasound)
endforeach()
