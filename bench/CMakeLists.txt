add_executable(bench_energy bench_energy.cpp)
target_compile_options(bench_energy PRIVATE ${SHELLNEWTON_WARNINGS})
target_compile_definitions(bench_energy PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
target_link_libraries(bench_energy PRIVATE shellnewton_lib OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)

add_executable(bench_newton bench_newton.cpp)
target_compile_options(bench_newton PRIVATE ${SHELLNEWTON_WARNINGS})
target_compile_definitions(bench_newton PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
target_link_libraries(bench_newton PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)

add_executable(bench_backends bench_backends.cpp)
target_compile_options(bench_backends PRIVATE ${SHELLNEWTON_WARNINGS})
target_compile_definitions(bench_backends PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
target_link_libraries(bench_backends PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)
add_executable(bench_quasi_newton bench_quasi_newton.cpp)
target_compile_options(bench_quasi_newton PRIVATE ${SHELLNEWTON_WARNINGS})
target_compile_definitions(bench_quasi_newton PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
target_link_libraries(bench_quasi_newton PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)
add_executable(bench_ldlt bench_ldlt.cpp)
target_compile_options(bench_ldlt PRIVATE ${SHELLNEWTON_WARNINGS})
target_compile_definitions(bench_ldlt PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
target_include_directories(bench_ldlt PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(bench_ldlt PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)
add_executable(bench_decimation bench_decimation.cpp)
target_compile_options(bench_decimation PRIVATE ${SHELLNEWTON_WARNINGS})
target_compile_definitions(bench_decimation PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
                                                    SHELLNEWTON_BENCH_RESULTS="${PROJECT_SOURCE_DIR}/bench/results")
target_link_libraries(bench_decimation PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)
add_executable(bench_cascade bench_cascade.cpp)
target_compile_options(bench_cascade PRIVATE ${SHELLNEWTON_WARNINGS})
target_compile_definitions(bench_cascade PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
target_link_libraries(bench_cascade PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)
add_executable(bench_scale bench_scale.cpp)
target_compile_options(bench_scale PRIVATE ${SHELLNEWTON_WARNINGS})
target_link_libraries(bench_scale PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)
add_executable(bench_work_precision bench_work_precision.cpp)
target_compile_options(bench_work_precision PRIVATE ${SHELLNEWTON_WARNINGS})
target_link_libraries(bench_work_precision PRIVATE shellnewton_cli_settings)
add_executable(make_icosphere make_icosphere.cpp)
target_compile_options(make_icosphere PRIVATE ${SHELLNEWTON_WARNINGS})
target_link_libraries(make_icosphere PRIVATE shellnewton_lib)
add_executable(bench_factor_size bench_factor_size.cpp)
target_compile_options(bench_factor_size PRIVATE ${SHELLNEWTON_WARNINGS})
target_include_directories(bench_factor_size PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(bench_factor_size PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)
add_executable(bench_table2 bench_table2.cpp)
target_compile_options(bench_table2 PRIVATE ${SHELLNEWTON_WARNINGS})
target_compile_definitions(bench_table2 PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
                                                SHELLNEWTON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(bench_table2 PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)

# The benchmark suite's quick mode (bench/run_suite.py --quick, at most 3
# minutes): CI runs it (ctest -L suite) so that the driver cannot rot; it
# fails when a benchmark fails to run or writes malformed output, never on times.
if(SHELLNEWTON_BUILD_TESTS)
  add_test(NAME bench_suite_quick
           COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/run_suite.py --quick --threads 1
                   --build-dir ${CMAKE_BINARY_DIR})
  set_tests_properties(bench_suite_quick PROPERTIES LABELS suite TIMEOUT 600)
  # The stability matrix's driver on a small matrix (bench/stability_matrix.py --quick).
  add_test(NAME bench_stability_matrix_quick
           COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/stability_matrix.py ${CMAKE_BINARY_DIR}
                   ${CMAKE_BINARY_DIR}/stability-matrix-quick --quick)
  set_tests_properties(bench_stability_matrix_quick PROPERTIES LABELS suite TIMEOUT 600)
endif()
