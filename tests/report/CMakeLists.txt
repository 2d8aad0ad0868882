edgevln_add_test(report_tests report-test.cpp LABELS report)

# The report in a real browser: Debian's Chromium driven by playwright-core (pinned in
# package-lock.json, installed by scripts/install-deps.sh), the network off.
add_test(NAME report_in_browser
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/browser-test.sh $<TARGET_FILE:edgevln-cli>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/test-tmp/report-browser)
set_tests_properties(report_in_browser PROPERTIES LABELS "report;browser" TIMEOUT 600)
