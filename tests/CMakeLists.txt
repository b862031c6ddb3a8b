include(GoogleTest)
# Test data is passed in from CMake, never hard-coded.
set(RACER_TEST_DEFINES
  RACER_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config"
  RACER_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
  RACER_SAMPLE_DATASET_DIR="${PROJECT_SOURCE_DIR}/datasets/sample"
  RACER_BINARY="$<TARGET_FILE:racer>")

# racer_add_tests(<label> <libs...>): one executable per *_test.cpp in the calling folder.
function(racer_add_tests label)
  file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
  foreach(src ${test_sources})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gmock GTest::gtest_main
      racer_build_options)
    target_compile_definitions(${name} PRIVATE ${RACER_TEST_DEFINES})
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
  endforeach()
endfunction()

foreach(dir core planning perception estimation control sim datasets apps integration)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
