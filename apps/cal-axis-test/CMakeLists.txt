calbench_app(cal-axis-test SOURCES main.cc document.cc report_page.cc DEPS app_common rigs_protocol cal_accuracy cal_io cal_report rigs_display fmt::fmt)
