foreach(t mirror_optics board_labelling closed_form refinement guidance detection)
  calbench_test(mirror_${t}_test SOURCES ${t}_test.cc DEPS cal_mirror)
endforeach()
