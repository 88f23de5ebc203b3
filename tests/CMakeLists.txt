find_package(GTest REQUIRED)
include(GoogleTest)

# One executable per test file; every test case is registered with CTest.
# Test files find the bundled meshes under SHELLNEWTON_DATA_DIR.
function(shellnewton_test name)
  add_executable(${name} ${name}.cpp)
  target_compile_options(${name} PRIVATE ${SHELLNEWTON_WARNINGS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/hessians ${PROJECT_SOURCE_DIR}/src
                                             ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
    SHELLNEWTON_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    SHELLNEWTON_CLI="$<TARGET_FILE:shellnewton_cli>")
  target_link_libraries(${name} PRIVATE shellnewton_lib GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 ${ARGN})
endfunction()

shellnewton_test(mesh_test)
shellnewton_test(membrane_test)
shellnewton_test(bending_test)
shellnewton_test(deformation_energy_test)
shellnewton_test(path_energy_test)
shellnewton_test(newton_test)
shellnewton_test(ipopt_test)
shellnewton_test(newton_cg_test)
shellnewton_test(scale_test)
shellnewton_test(kinsol_test)
shellnewton_test(table2_test PROPERTIES LABELS slow TIMEOUT 1800)
target_include_directories(table2_test PRIVATE ${PROJECT_SOURCE_DIR}/bench)
shellnewton_test(concentric_test)
target_include_directories(concentric_test PRIVATE ${PROJECT_SOURCE_DIR}/bench)
shellnewton_test(cli_test)
add_dependencies(cli_test shellnewton_cli)
target_link_libraries(cli_test PRIVATE nlohmann_json::nlohmann_json)
shellnewton_test(solve_cli_test)
add_dependencies(solve_cli_test shellnewton_cli)
target_link_libraries(solve_cli_test PRIVATE nlohmann_json::nlohmann_json)

# Builds a tiny consumer against the installed package (find_package(shellnewton)).
add_test(NAME install_consumer
         COMMAND ${CMAKE_COMMAND}
                 -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DBUILD_DIR=${PROJECT_BINARY_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.cmake)
shellnewton_test(projected_hessian_test)
shellnewton_test(quasi_newton_test)
shellnewton_test(quasi_newton_slow_test PROPERTIES LABELS slow TIMEOUT 1800)
shellnewton_test(backend_interface_test)
shellnewton_test(sparse_ldlt_test)
shellnewton_test(sparse_cholesky_test)
target_link_libraries(sparse_cholesky_test PRIVATE OpenMP::OpenMP_CXX)  # the OpenMP setting a factorisation leaves
shellnewton_test(render_test)
add_dependencies(render_test shellnewton_cli)
shellnewton_test(shell_pair_test)
shellnewton_test(bad_input_test)
add_dependencies(bad_input_test shellnewton_cli)
shellnewton_test(cascade_test)
shellnewton_test(multilevel_test)
shellnewton_test(decimate_cli_test)
add_dependencies(decimate_cli_test shellnewton_cli)
shellnewton_test(cascade_cli_test)
add_dependencies(cascade_cli_test shellnewton_cli)
target_link_libraries(cascade_cli_test PRIVATE nlohmann_json::nlohmann_json)
shellnewton_test(cascade_slow_test PROPERTIES LABELS slow TIMEOUT 1800)
shellnewton_test(fold_test)
shellnewton_test(stability_test)
shellnewton_test(snap_through_slow_test PROPERTIES LABELS slow TIMEOUT 1800)
