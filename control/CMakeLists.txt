# racer::control: drag-aware quadrotor prediction model, flat reference sampling, MPC.
find_package(Ceres REQUIRED)
file(GLOB RACER_CONTROL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(racer_control ${RACER_CONTROL_SOURCES})
add_library(racer::control ALIAS racer_control)
target_include_directories(racer_control PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_control PUBLIC racer::core PRIVATE Ceres::ceres racer_build_options)

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_control)  # exported as racer::control
