# racer::harness: closed-loop simulation around the runtime pipeline (simulated clock, camera,
# quadrotor) and its scoring on the truth.
add_library(racer_harness src/batch.cpp src/closed_loop.cpp src/faults.cpp src/planner_experiments.cpp
  src/prediction_error.cpp)
add_library(racer::harness ALIAS racer_harness)
target_include_directories(racer_harness PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_harness PUBLIC racer::runtime racer::sim PRIVATE racer_build_options)

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_harness)  # exported as racer::harness
