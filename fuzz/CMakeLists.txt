# libFuzzer targets (docs/fuzzing.md): only the readers' sources, built with
# the fuzzer and AddressSanitizer + UndefinedBehaviorSanitizer (clang only).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus 3 REQUIRED)

set(SHELLNEWTON_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)

function(shellnewton_fuzzer name)
  add_executable(${name} ${name}.cpp ${ARGN})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/src)
  target_compile_options(${name} PRIVATE ${SHELLNEWTON_FUZZ_FLAGS} ${SHELLNEWTON_WARNINGS})
  target_link_options(${name} PRIVATE ${SHELLNEWTON_FUZZ_FLAGS})
  target_link_libraries(${name} PRIVATE Eigen3::Eigen)
endfunction()

shellnewton_fuzzer(fuzz_mesh_readers ${PROJECT_SOURCE_DIR}/src/mesh/io.cpp ${PROJECT_SOURCE_DIR}/src/mesh/validate.cpp
                   ${PROJECT_SOURCE_DIR}/src/mesh/topology.cpp)
shellnewton_fuzzer(fuzz_scene ${PROJECT_SOURCE_DIR}/src/cli/scene.cpp)
target_link_libraries(fuzz_scene PRIVATE nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
target_compile_definitions(fuzz_scene PRIVATE SHELLNEWTON_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
