# libFuzzer harnesses: one executable per fuzz/*_fuzz.cpp (new harnesses are picked up by the
# glob). Built only with clang and -DRACER_FUZZ=ON, in the instrumented tree that the ASan test
# run shares (scripts/asan_tree.sh configures build-asan/; scripts/fuzz.sh SECONDS runs them).
# The racer libraries get -fsanitize=fuzzer-no-link,address,undefined through
# racer_build_options (top-level CMakeLists.txt); the harnesses link -fsanitize=fuzzer.
# The loaders (racer::io) and the CLI sources of `racer traj` / `racer plan` are compiled into a
# small support library here instead of linking racer::apps, so that `--target racer_fuzz`
# alone does not build perception and control.
set(apps_dir ${PROJECT_SOURCE_DIR}/apps/src)
add_library(racer_fuzz_apps STATIC
  ${apps_dir}/command.cpp ${apps_dir}/cmd_traj.cpp ${apps_dir}/cmd_plan.cpp)
target_include_directories(racer_fuzz_apps PUBLIC ${PROJECT_SOURCE_DIR}/apps/include)
target_link_libraries(racer_fuzz_apps PUBLIC racer::io racer::link nlohmann_json::nlohmann_json
  CLI11::CLI11 PRIVATE racer_build_options)

file(GLOB fuzz_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
set(RACER_FUZZ_TARGETS "")
foreach(src ${fuzz_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE racer_fuzz_apps racer_build_options)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${name} PRIVATE
    RACER_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config"
    RACER_SAMPLE_DATASET_DIR="${PROJECT_SOURCE_DIR}/datasets/sample")
  list(APPEND RACER_FUZZ_TARGETS ${name})
endforeach()
add_custom_target(racer_fuzz DEPENDS ${RACER_FUZZ_TARGETS})
