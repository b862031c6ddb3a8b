# racer::link: MAVLink v2 codec, frame conventions (NED/FRD <-> world z-up/FLU), UDP and serial
# transports, a link-level offboard client, a simulated MAVLink vehicle, and the flight side of
# `racer fly` / `racer sitl` (the runtime pipeline with MAVLink odometry and commands; the
# simulator as an autopilot on its own threads, scored like the harness).
add_library(racer_link
  src/mavlink.cpp
  src/messages.cpp
  src/frames.cpp
  src/transport.cpp
  src/offboard_client.cpp
  src/sim_vehicle.cpp
  src/flight_link.cpp
  src/flight_report.cpp
  src/sitl.cpp
  src/sitl_session.cpp)
add_library(racer::link ALIAS racer_link)
target_include_directories(racer_link PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
find_package(Threads REQUIRED)
target_link_libraries(racer_link PUBLIC racer::core racer::sim racer::runtime racer::datasets
  racer::harness nlohmann_json::nlohmann_json PRIVATE Threads::Threads racer_build_options)

include(${PROJECT_SOURCE_DIR}/cmake/RacerInstall.cmake)
racer_install_module(racer_link)  # exported as racer::link
