# racer::datasets: recorded depth data (docs/ARCHITECTURE.md "Datasets"). Shared types (DepthImage,
# PoseHistory, SkipLog, DepthSource) and the TUM RGB-D layout reader / writer. This is the I/O
# module: it reads and writes files, but knows no YAML (camera.yaml / track.yaml are parsed by
# the loaders in racer::apps).
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)
file(GLOB RACER_DATASETS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(racer_datasets ${RACER_DATASETS_SOURCES})
add_library(racer::datasets ALIAS racer_datasets)
target_include_directories(racer_datasets PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_include_directories(racer_datasets SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(racer_datasets PUBLIC racer::core ${OpenCV_LIBS} PRIVATE racer_build_options)

# ROS1 bags (rosbag_source.cpp) and OpenNI2 cameras (live_openni2.cpp) are optional system
# libraries: without them the module still builds and those inputs fail with a one-line error.
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
find_package(RosbagStorage)  # cmake/FindRosbagStorage.cmake
find_package(PkgConfig)
if(PkgConfig_FOUND)
  pkg_check_modules(OpenNI2 IMPORTED_TARGET libopenni2)
endif()
if(RosbagStorage_FOUND)
  target_link_libraries(racer_datasets PRIVATE RosbagStorage::RosbagStorage)
  target_compile_definitions(racer_datasets PUBLIC RACER_HAVE_ROSBAG=1)
else()
  set_source_files_properties(src/rosbag_source.cpp PROPERTIES HEADER_FILE_ONLY ON)
endif()
if(OpenNI2_FOUND)
  target_link_libraries(racer_datasets PRIVATE PkgConfig::OpenNI2)
  target_compile_definitions(racer_datasets PRIVATE RACER_HAVE_OPENNI2=1)
endif()
target_link_libraries(racer_datasets PRIVATE Threads::Threads)  # live grabber thread

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_datasets)  # exported as racer::datasets
