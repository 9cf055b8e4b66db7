# The analysis of the run-time-against-error benchmark (bench/accuracy) on synthetic data with
# known answers: Pareto front, noise threshold, profile norms. Python, no engine run: < 1 s.
add_test(NAME accuracy_analysis_known_answers
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_accuracy_lib.py
                 ${PROJECT_SOURCE_DIR}/bench/accuracy)
set_tests_properties(accuracy_analysis_known_answers PROPERTIES LABELS unit TIMEOUT 30)
