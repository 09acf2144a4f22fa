# Runs the eval-chain binary (built first) on logs made from simulations
# with known truth; the report page's figure specs are checked too.
calbench_test(eval_chain_evaluate_test
  SOURCES evaluate_test.cc
  DEPS eval_chain_app_support rigs_motion)
add_dependencies(eval_chain_evaluate_test eval-chain)

# eval-chain run's argument checks (calibrations, --set).
calbench_test(eval_chain_live_run_test SOURCES live_run_test.cc DEPS eval_chain_app_support)

# eval-chain run end to end on the simulated benches (cheap parameters).
calbench_test(eval_chain_run_test SOURCES run_test.cc DEPS cal_chain cal_io cal_camera)
add_dependencies(eval_chain_run_test eval-chain)
