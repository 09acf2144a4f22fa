calbench_module(rigs_motion
  SOURCES clock.cc device.cc trapezoid.cc stepper_axis.cc noise.cc sim_stage.cc robot.cc
          digital_io.cc
  DEPS cal_geometry Eigen3::Eigen)
