calbench_app(eval-chain SOURCES main.cc report_page.cc DEPS cal_chain cal_io cal_report rigs_display)
