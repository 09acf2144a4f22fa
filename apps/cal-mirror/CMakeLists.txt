# cal-mirror: mirror-based camera-to-transducer calibration (issue 5).
# The support library holds everything but main(), so that the app's tests
# drive the same code. render.cc (rigs/camera) and the io-facing files are
# separate translation units: rigs/camera and libcal/io both declare
# calbench::Frame, Camera and Target.
calbench_module(cal_mirror_app_support
  SOURCES render.cc
  DEPS cal_mirror rigs_camera)
