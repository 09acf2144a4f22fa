calbench_module(rigs_gpiod
  SOURCES gpio_lines.cc gpiod_stage.cc
  DEPS rigs_motion PkgConfig::GPIODCXX)
