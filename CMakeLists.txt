cmake_minimum_required(VERSION 3.20)
project(shellnewton VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

option(SHELLNEWTON_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(SHELLNEWTON_BUILD_BENCH "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(SHELLNEWTON_WERROR "Treat build warnings as errors" OFF)
# Off by default, so that a build runs on any x86-64 machine; on, the kernels
# use the building machine's vector units (AVX2, FMA). The measured gain is
# in docs/native_vs_portable.md.
option(SHELLNEWTON_NATIVE "Optimise for the building machine (-march=native)" OFF)

# libFuzzer targets for the mesh readers and the scene parser, and nothing
# else (they need none of the solver libraries): docs/fuzzing.md.
option(SHELLNEWTON_FUZZ "Build only the libFuzzer targets (clang)" OFF)
if(SHELLNEWTON_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SHELLNEWTON_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  set(SHELLNEWTON_WARNINGS -Wall -Wextra -Wpedantic -Werror)
  add_subdirectory(fuzz)
  return()
endif()

include(GNUInstallDirs)
# Relative, so that an installed tree works wherever it is installed.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
include(shellnewtonDependencies)

set(SHELLNEWTON_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
if(SHELLNEWTON_WERROR)
  list(APPEND SHELLNEWTON_WARNINGS -Werror)
endif()
# No contraction of a*b+c into fused multiply-adds outside Eigen's own
# kernels: exact invariants (W[M, M] = 0, a collapsed triangle's zero area)
# rely on each product being rounded as written.
add_compile_options(-ffp-contract=off)
if(SHELLNEWTON_NATIVE)
  # AVX-512 is left out: GCC 12 reports false maybe-uninitialized warnings in
  # its AVX-512 intrinsics as inlined by Eigen, and AVX2 + FMA carry the gain.
  add_compile_options(-march=native -mno-avx512f)
  # GCC 12 reports out-of-bounds reads in Eigen's AVX code for 3-vectors
  # (a 256-bit load on a path that its alignment checks never take): a known
  # false positive of -Warray-bounds, silenced only for these builds.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    add_compile_options(-Wno-array-bounds)
  endif()
endif()
# AddressSanitizer and UndefinedBehaviorSanitizer for the whole build
# (scripts/run-checks.sh runs the fast tests with it; suppressions for the
# libraries we link are in tests/sanitizers/).
option(SHELLNEWTON_SANITIZE "Build with -fsanitize=address,undefined" OFF)
if(SHELLNEWTON_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# Eigen's heap alignment depends on the instruction set a file is compiled
# for; fixing it keeps the library's and its users' allocations compatible
# (Eigen objects cross the API), whatever flags the user compiles with.
set(SHELLNEWTON_EIGEN_ALIGNMENT EIGEN_MAX_ALIGN_BYTES=32)

configure_file(include/shellnewton/config.h.in
               ${CMAKE_CURRENT_BINARY_DIR}/include/shellnewton/config.h @ONLY)

# The library: mesh I/O, the energy kernels (hessians/), assembly.
add_library(shellnewton_lib SHARED
  hessians/membrane.cpp
  hessians/second_fundamental_form.cpp
  hessians/bending.cpp
  src/mesh/io.cpp
  src/mesh/topology.cpp
  src/mesh/validate.cpp
  src/energy/material.cpp
  src/energy/deformation_energy.cpp
  src/energy/path_energy.cpp
  src/energy/hessian_pattern.cpp
  src/linalg/sparse_cholesky.cpp
  src/linalg/sparse_ldlt.cpp
  src/solvers/monitor.cpp
  src/solvers/newton.cpp
  src/solvers/ipopt.cpp
  src/solvers/newton_cg.cpp
  src/solvers/indefiniteness_probe.cpp
  src/solvers/shell_preconditioner.cpp
  src/solvers/steihaug_cg.cpp
  src/solvers/kinsol.cpp
  src/solvers/line_search.cpp
  src/solvers/quasi_newton.cpp
  src/solvers/solve.cpp
  src/solvers/rigid_modes.cpp
  src/solvers/second_order_check.cpp
  src/solvers/saddle_escape.cpp
  src/io/output.cpp
  src/io/vtk_series.cpp
  src/io/shell_pair.cpp
  src/io/solved_path.cpp
  src/multilevel/temporal.cpp
  src/multilevel/cascade.cpp
  src/multilevel/simultaneous_quadrics.cpp
  src/multilevel/hierarchy.cpp
  src/multilevel/prolongation.cpp
  src/multilevel/write_levels.cpp
)
# OpenMesh's VectorT leaves its coordinates uninitialised by design, and GCC
# reports that as maybe-uninitialized where the decimater's properties grow.
set_source_files_properties(src/multilevel/hierarchy.cpp src/multilevel/simultaneous_quadrics.cpp
                            PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
add_library(shellnewton::shellnewton ALIAS shellnewton_lib)
set_target_properties(shellnewton_lib PROPERTIES OUTPUT_NAME shellnewton EXPORT_NAME shellnewton)
target_include_directories(shellnewton_lib
  PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE
    ${CMAKE_CURRENT_SOURCE_DIR}/hessians
    ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(shellnewton_lib PRIVATE ${SHELLNEWTON_WARNINGS})
target_link_options(shellnewton_lib PRIVATE -Wl,--no-undefined)
target_compile_definitions(shellnewton_lib PUBLIC ${SHELLNEWTON_EIGEN_ALIGNMENT})
target_link_libraries(shellnewton_lib
  PUBLIC Eigen3::Eigen
  PRIVATE OpenMeshCore OpenMeshTools OpenMP::OpenMP_CXX
          shellnewton::cholmod shellnewton::ipopt
          SUNDIALS::kinsol_shared SUNDIALS::nvecserial_shared SUNDIALS::sunmatrixsparse_shared
          nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus ${CMAKE_DL_LIBS})
target_link_libraries(shellnewton_lib PRIVATE shellnewton::mumps)

# The settings of `shellnewton solve` (scene files, the cascade's settings),
# shared by the command-line tool and bench_work_precision, which reads
# scenes as the tool does.
add_library(shellnewton_cli_settings OBJECT src/cli/command.cpp src/cli/scene.cpp src/cli/cascade_settings.cpp)
target_compile_options(shellnewton_cli_settings PRIVATE ${SHELLNEWTON_WARNINGS})
target_include_directories(shellnewton_cli_settings PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(shellnewton_cli_settings PUBLIC shellnewton_lib CLI11::CLI11 nlohmann_json::nlohmann_json
                                                      tomlplusplus::tomlplusplus)

# The command-line tool.
add_executable(shellnewton_cli src/cli/main.cpp src/cli/energy_commands.cpp src/cli/solve_command.cpp
                               src/cli/render_command.cpp src/cli/guarded_solve.cpp src/cli/decimate_command.cpp)
set_target_properties(shellnewton_cli PROPERTIES OUTPUT_NAME shellnewton)
target_compile_options(shellnewton_cli PRIVATE ${SHELLNEWTON_WARNINGS})
target_link_libraries(shellnewton_cli PRIVATE shellnewton_cli_settings)
# shellnewton render draws with src/cli/render.py: installed in share/shellnewton,
# copied beside the executable's share/shellnewton in the build tree.
set(SHELLNEWTON_PYTHON "/usr/bin/python3" CACHE FILEPATH "python3 with numpy and matplotlib, for shellnewton render")
file(RELATIVE_PATH SHELLNEWTON_SCRIPT_DIR "/${CMAKE_INSTALL_BINDIR}" "/${CMAKE_INSTALL_DATADIR}/shellnewton")
target_compile_definitions(shellnewton_cli PRIVATE SHELLNEWTON_PYTHON="${SHELLNEWTON_PYTHON}"
                                                   SHELLNEWTON_SCRIPT_DIR="${SHELLNEWTON_SCRIPT_DIR}")
configure_file(src/cli/render.py ${CMAKE_CURRENT_BINARY_DIR}/share/shellnewton/render.py COPYONLY)

# Installation as a CMake package: find_package(shellnewton), target shellnewton::shellnewton.
include(CMakePackageConfigHelpers)
install(TARGETS shellnewton_lib shellnewton_cli EXPORT shellnewtonTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES src/cli/render.py DESTINATION ${CMAKE_INSTALL_DATADIR}/shellnewton)
install(DIRECTORY include/shellnewton DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} PATTERN "*.in" EXCLUDE)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/include/shellnewton/config.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/shellnewton)
install(EXPORT shellnewtonTargets NAMESPACE shellnewton::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/shellnewton)
configure_package_config_file(cmake/shellnewtonConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/shellnewtonConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/shellnewton)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/shellnewtonConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/shellnewtonConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/shellnewtonConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/shellnewton)

if(SHELLNEWTON_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SHELLNEWTON_BUILD_BENCH)
  add_subdirectory(bench)
endif()
