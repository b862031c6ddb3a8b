# racer::link: MAVLink v2 codec, frame conventions (NED/FRD <-> world z-up/FLU), UDP and serial
# transports, a link-level offboard client and a simulated MAVLink vehicle. Depends on core and
# sim only (the simulated vehicle wraps sim::QuadrotorSim).
add_library(racer_link
  src/mavlink.cpp
  src/messages.cpp
  src/frames.cpp
  src/transport.cpp
  src/offboard_client.cpp
  src/sim_vehicle.cpp)
add_library(racer::link ALIAS racer_link)
target_include_directories(racer_link PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_link PUBLIC racer::core racer::sim PRIVATE racer_build_options)

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_link)  # exported as racer::link
