# A project that uses the installed shellnewton package and nothing else of its tree.
cmake_minimum_required(VERSION 3.20)
project(shellnewton_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(shellnewton REQUIRED)
# run.cmake passes the prefix it installed into: make sure that is what was found.
if(DEFINED EXPECTED_PREFIX)
  string(FIND "${shellnewton_DIR}" "${EXPECTED_PREFIX}/" position)
  if(NOT position EQUAL 0)
    message(FATAL_ERROR "found shellnewton in ${shellnewton_DIR}, not under ${EXPECTED_PREFIX}")
  endif()
endif()
message(STATUS "shellnewton ${shellnewton_VERSION} from ${shellnewton_DIR}")
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE shellnewton::shellnewton)
