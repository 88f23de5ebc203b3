find_package(benchmark REQUIRED)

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
target_compile_definitions(bench_quasi_newton PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
                                                      SHELLNEWTON_BENCH_RESULTS="${PROJECT_SOURCE_DIR}/bench/results")
target_link_libraries(bench_quasi_newton PRIVATE shellnewton_lib nlohmann_json::nlohmann_json)
