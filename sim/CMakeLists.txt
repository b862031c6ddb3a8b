# racer::sim: worlds built from track files, depth rendering, (later) quadrotor simulation.
# Sources are globbed so that simulator units (e.g. src/quadrotor*.cpp) can be added without
# touching this file. Depends on core only (no PCL / OpenCV).
file(GLOB RACER_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(racer_sim ${RACER_SIM_SOURCES})
add_library(racer::sim ALIAS racer_sim)
target_include_directories(racer_sim PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_sim PUBLIC racer::core Threads::Threads PRIVATE racer_build_options)

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_sim)  # exported as racer::sim
