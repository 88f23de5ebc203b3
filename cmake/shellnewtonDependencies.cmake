# All dependencies come from Debian packages (see README.md, "Set-up").
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(SUNDIALS 6.4 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus 3 REQUIRED)
find_package(CLI11 2 REQUIRED)
find_package(PkgConfig REQUIRED)

# CHOLMOD (SuiteSparse 5.12 ships no CMake package).
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)
add_library(shellnewton::cholmod INTERFACE IMPORTED)
target_include_directories(shellnewton::cholmod SYSTEM INTERFACE ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(shellnewton::cholmod INTERFACE ${CHOLMOD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY})

# Ipopt 3.11, built by Debian against MUMPS.
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt>=3.11)
add_library(shellnewton::ipopt INTERFACE IMPORTED)
target_link_libraries(shellnewton::ipopt INTERFACE PkgConfig::IPOPT)

# MUMPS, sequential (libmumps-seq-dev: the build Ipopt links), for the kinsol
# backend's symmetric-indefinite LDLᵀ. Debian ships no CMake package.
find_path(MUMPS_INCLUDE_DIR dmumps_c.h REQUIRED)
find_library(DMUMPS_SEQ_LIBRARY dmumps_seq REQUIRED)
add_library(shellnewton::mumps INTERFACE IMPORTED)
target_include_directories(shellnewton::mumps SYSTEM INTERFACE ${MUMPS_INCLUDE_DIR})
target_link_libraries(shellnewton::mumps INTERFACE ${DMUMPS_SEQ_LIBRARY})

# The BLAS that CHOLMOD and MUMPS load is chosen by Debian's alternatives
# (libblas.so.3). Any optimised one will do (OpenBLAS, BLIS, MKL, ATLAS); the
# reference BLAS (Debian's libblas3, in <libdir>/blas/) makes supernodal
# factorisation several times slower, so it is accepted with a warning.
find_library(SHELLNEWTON_SYSTEM_BLAS NAMES libblas.so.3 blas REQUIRED)
get_filename_component(SHELLNEWTON_BLAS_LIBRARY "${SHELLNEWTON_SYSTEM_BLAS}" REALPATH)
get_filename_component(shellnewton_blas_folder "${SHELLNEWTON_BLAS_LIBRARY}" DIRECTORY)
get_filename_component(shellnewton_blas_folder "${shellnewton_blas_folder}" NAME)
if(shellnewton_blas_folder STREQUAL "blas" OR SHELLNEWTON_BLAS_LIBRARY MATCHES "refblas|netlib")
  message(WARNING "libblas.so.3 resolves to the reference BLAS (${SHELLNEWTON_BLAS_LIBRARY}): "
                  "CHOLMOD's and MUMPS' factorisations will be several times slower. Install an "
                  "optimised BLAS (apt-get install libopenblas-dev) or select one with "
                  "update-alternatives --config libblas.so.3-x86_64-linux-gnu")
else()
  message(STATUS "BLAS behind CHOLMOD and MUMPS: ${SHELLNEWTON_BLAS_LIBRARY}")
endif()
