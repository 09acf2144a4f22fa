# Runs the eval-chain binary (built first) on logs made from simulations
# with known truth; the report page's figure specs are checked too.
calbench_test(eval_chain_evaluate_test
  SOURCES evaluate_test.cc ${PROJECT_SOURCE_DIR}/apps/eval-chain/report_page.cc
  DEPS cal_chain cal_io cal_report rigs_display rigs_motion)
add_dependencies(eval_chain_evaluate_test eval-chain)
