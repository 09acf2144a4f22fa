# libgpiod stand-in: the gpiod_* C functions libgpiodcxx 1.6 calls, wired to
# a simulated carriage. Only gpiod.h is used (for the structs); the real
# libgpiod is not linked.
add_library(gpiod_standin SHARED gpiod_standin.cc)
target_include_directories(gpiod_standin PRIVATE ${GPIODCXX_INCLUDE_DIRS})
target_link_libraries(gpiod_standin PUBLIC rigs_motion)
calbench_warnings(gpiod_standin)

# The driver test runs the real libgpiodcxx over the stand-in. LD_PRELOAD
# makes the stand-in's gpiod_* win over libgpiod.so.2 whatever the link order.
# It links the stand-in too, for its control API.
add_executable(rigs_gpiod_axis_test gpiod_axis_test.cc)
target_link_libraries(rigs_gpiod_axis_test PRIVATE gpiod_standin rigs_gpiod rigs_protocol
                      GTest::gtest GTest::gmock GTest::gtest_main)
calbench_warnings(rigs_gpiod_axis_test)
gtest_discover_tests(rigs_gpiod_axis_test DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 600 ENVIRONMENT "LD_PRELOAD=$<TARGET_FILE:gpiod_standin>")
