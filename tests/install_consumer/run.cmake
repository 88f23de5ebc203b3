# Installs the build tree BUILD_DIR into a prefix under WORK_DIR, then builds
# and runs a consumer that uses only the installed package:
#   cmake -DSOURCE_DIR=... -DBUILD_DIR=... -DWORK_DIR=... -P run.cmake
foreach(var SOURCE_DIR BUILD_DIR WORK_DIR)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "run.cmake: -D${var}=... is required")
  endif()
endforeach()

set(prefix "${WORK_DIR}/prefix")
set(consumer_build "${WORK_DIR}/consumer-build")
# Start clean, so that a stale prefix cannot hide a missing install rule.
file(REMOVE_RECURSE "${prefix}" "${consumer_build}")

function(run_step what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE status OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT status EQUAL 0)
    message(FATAL_ERROR "install_consumer: ${what} failed (${status}):\n${out}\n${err}")
  endif()
  message(STATUS "install_consumer: ${what}: ok\n${out}")
endfunction()

run_step("cmake --install" ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")
run_step("configure the consumer"
         ${CMAKE_COMMAND} -S "${SOURCE_DIR}/tests/install_consumer/consumer" -B "${consumer_build}"
         "-DCMAKE_PREFIX_PATH=${prefix}" "-DEXPECTED_PREFIX=${prefix}" -DCMAKE_BUILD_TYPE=Release
         -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
run_step("build the consumer" ${CMAKE_COMMAND} --build "${consumer_build}")
run_step("run the consumer" "${consumer_build}/consumer"
         "${SOURCE_DIR}/data/simple/square4.ply" "${SOURCE_DIR}/data/simple/square4_bent.ply")
# The installed executable must find the installed library from any prefix.
run_step("run the installed shellnewton" "${prefix}/bin/shellnewton" energy
         --undeformed "${SOURCE_DIR}/data/simple/square4.ply" --deformed "${SOURCE_DIR}/data/simple/square4_bent.ply")
# The installed render finds its installed script (share/shellnewton/render.py).
set(path_dir "${WORK_DIR}/path")
file(REMOVE_RECURSE "${path_dir}")
run_step("run the installed shellnewton solve" "${prefix}/bin/shellnewton" solve --quiet --steps 2
         --start "${SOURCE_DIR}/data/simple/square4.ply" --end "${SOURCE_DIR}/data/simple/square4_bent.ply"
         --out "${path_dir}")
run_step("run the installed shellnewton render" "${prefix}/bin/shellnewton" render "${path_dir}")
if(NOT EXISTS "${path_dir}/path_w_mem.png" OR NOT EXISTS "${path_dir}/path_superimposed.png")
  message(FATAL_ERROR "install_consumer: shellnewton render wrote no pictures into ${path_dir}")
endif()
