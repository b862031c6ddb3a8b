# racer::io: the edge where files become configuration: YAML fields with one-line errors, the
# track / quadrotor / camera / planner loaders, and the recorded inputs of replay (TUM layout,
# ROS1 bags). The CLI and the Python bindings share it; core modules never read files.
add_library(racer_io src/yaml_field.cpp src/loaders.cpp src/planner_config.cpp
  src/replay_input.cpp src/replay_bag.cpp)
add_library(racer::io ALIAS racer_io)
target_include_directories(racer_io PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_io PUBLIC racer::core racer::planning racer::datasets yaml-cpp
  PRIVATE racer_build_options)
target_compile_definitions(racer_io PRIVATE
  RACER_SOURCE_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
