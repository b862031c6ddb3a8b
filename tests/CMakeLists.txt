include(GoogleTest)
# Test data is passed in from CMake, never hard-coded.
set(RACER_TEST_DEFINES
  RACER_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config"
  RACER_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
  RACER_SAMPLE_DATASET_DIR="${PROJECT_SOURCE_DIR}/datasets/sample"
  RACER_BINARY="$<TARGET_FILE:racer>")

# ROS1 test bags, written at build time from the sample dataset with the official rosbag Python
# API (tests/data/bags/make_bags.py; python3-rosbag from scripts/install_deps.sh). Without it the
# bag tests skip and say why.
execute_process(COMMAND /usr/bin/python3 -c "import rosbag, sensor_msgs.msg, nav_msgs.msg"
  RESULT_VARIABLE RACER_ROSBAG_PYTHON_RESULT OUTPUT_QUIET ERROR_QUIET)
if(RACER_ROSBAG_PYTHON_RESULT EQUAL 0 AND TARGET racer_datasets)
  set(RACER_TEST_BAG_DIR ${PROJECT_BINARY_DIR}/test_bags)
  set(bag_names depth16 depth32_odom_bz2 depth16_lz4 bad_frames)
  list(TRANSFORM bag_names PREPEND ${RACER_TEST_BAG_DIR}/ OUTPUT_VARIABLE bag_files)
  list(TRANSFORM bag_files APPEND .bag)
  add_custom_command(OUTPUT ${bag_files}
    COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/data/bags/make_bags.py
      ${PROJECT_SOURCE_DIR}/datasets/sample ${RACER_TEST_BAG_DIR} --max-frames 12
    DEPENDS ${PROJECT_SOURCE_DIR}/tests/data/bags/make_bags.py
      ${PROJECT_SOURCE_DIR}/datasets/sample/depth.txt
      ${PROJECT_SOURCE_DIR}/datasets/sample/groundtruth.txt
    COMMENT "Writing ROS1 test bags from datasets/sample")
  add_custom_target(racer_test_bags DEPENDS ${bag_files})
  list(APPEND RACER_TEST_DEFINES RACER_TEST_BAG_DIR="${RACER_TEST_BAG_DIR}"
    RACER_TEST_BAG_FRAMES=12)
endif()

# Tests of wall-clock real-time behaviour (frame drops, latency) run alone, never beside
# another test competing for the two cores.
set(RACER_REAL_TIME_TESTS live_command_test sitl_command_test)

# racer_add_tests(<label> <libs...>): one executable per *_test.cpp in the calling folder. Its
# tests carry <label> and the folder's name (`ctest -L planning`, the sanitizer steps' labels).
function(racer_add_tests label)
  file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
  # The folder's name as a second label on every test of the folder (directory property: a
  # list would not survive gtest_discover_tests' PROPERTIES).
  get_filename_component(folder ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  if(NOT folder STREQUAL label)
    set_property(DIRECTORY APPEND PROPERTY LABELS ${folder})
  endif()
  foreach(src ${test_sources})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gmock GTest::gtest_main
      racer_build_options)
    target_compile_definitions(${name} PRIVATE ${RACER_TEST_DEFINES})
    set(serial FALSE)
    if(name IN_LIST RACER_REAL_TIME_TESTS)
      set(serial TRUE)
    endif()
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} RUN_SERIAL ${serial}
      DISCOVERY_TIMEOUT 60)
  endforeach()
endfunction()

foreach(dir core planning perception estimation control sim datasets runtime link viz harness apps integration)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
foreach(test rosbag_source_test replay_bag_command_test)
  if(TARGET ${test} AND TARGET racer_test_bags)
    add_dependencies(${test} racer_test_bags)
  endif()
endforeach()
