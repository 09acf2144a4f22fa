calbench_module(cal_chain
  SOURCES statistics.cc robot_chain.cc needle_protocols.cc chain_log.cc evaluation.cc error_budget.cc
  DEPS cal_geometry cal_io cal_camera cal_accuracy Ceres::ceres Boost::headers)
