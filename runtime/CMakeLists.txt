# racer::runtime: the one perception -> tracking -> planning -> control pipeline that
# simulation, replay, live and flight share, with its plan arbiter and plan executors.
add_library(racer_runtime
  src/controller.cpp
  src/evaluation.cpp
  src/gate_progress.cpp
  src/perception_stage.cpp
  src/pipeline.cpp
  src/plan_arbiter.cpp
  src/plan_executor.cpp
  src/replay.cpp)
add_library(racer::runtime ALIAS racer_runtime)
target_include_directories(racer_runtime PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_runtime
  PUBLIC racer::core racer::perception racer::estimation racer::planning racer::control
    Threads::Threads
  PRIVATE racer_build_options)

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_runtime)  # exported as racer::runtime
