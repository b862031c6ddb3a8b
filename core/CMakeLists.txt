add_library(racer_core
  src/piecewise_polynomial.cpp
  src/time_function.cpp
  src/params.cpp
  src/status.cpp
  src/worker_pool.cpp)
add_library(racer::core ALIAS racer_core)
target_include_directories(racer_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_core PUBLIC Eigen3::Eigen Threads::Threads PRIVATE racer_build_options)
target_compile_features(racer_core PUBLIC cxx_std_17)

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_core)  # exported as racer::core
