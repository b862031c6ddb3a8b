find_package(Ceres REQUIRED)
# Sources are globbed so that planner units can be added without touching this file.
file(GLOB RACER_PLANNING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(racer_planning ${RACER_PLANNING_SOURCES})
add_library(racer::planning ALIAS racer_planning)
target_include_directories(racer_planning PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_planning PUBLIC racer::core Threads::Threads PRIVATE Ceres::ceres
  racer_build_options)

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_planning)  # exported as racer::planning
