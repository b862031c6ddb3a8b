# racer::perception: depth frame -> point cloud, ring / rectangle gate detector, obstacle
# detector. PCL (sample consensus) is a private implementation detail; no OpenCV here (the edge
# code in racer::apps decodes depth files and links OpenCV itself).
find_package(PCL 1.10 REQUIRED COMPONENTS common sample_consensus)
file(GLOB RACER_PERCEPTION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(racer_perception ${RACER_PERCEPTION_SOURCES})
add_library(racer::perception ALIAS racer_perception)
target_include_directories(racer_perception PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_include_directories(racer_perception SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(racer_perception PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(racer_perception PUBLIC racer::core
  PRIVATE ${PCL_LIBRARIES} racer_build_options)
if(RACER_SANITIZE)
  # Under AddressSanitizer Eigen drops its "glibc malloc is 16-byte aligned" assumption and
  # switches to its own offset allocation, while the prebuilt (non-ASan) PCL frees Eigen buffers
  # that cross the library boundary with plain free(): keep this target on plain malloc
  # (ASan's allocator is 16-byte aligned too). Public headers only use fixed-size Eigen types.
  target_compile_definitions(racer_perception PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_perception)  # exported as racer::perception
