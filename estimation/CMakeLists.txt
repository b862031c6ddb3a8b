# racer::estimation: per-gate / per-obstacle Kalman trackers, association, prior-map fusion.
file(GLOB RACER_ESTIMATION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(racer_estimation ${RACER_ESTIMATION_SOURCES})
add_library(racer::estimation ALIAS racer_estimation)
target_include_directories(racer_estimation PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_estimation PUBLIC racer::core PRIVATE racer_build_options)

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_estimation)  # exported as racer::estimation
