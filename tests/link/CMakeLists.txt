racer_add_tests(link racer::link)
# The interop test runs node-mavlink (tests/link/node, installed by scripts/install_node_deps.sh).
find_program(RACER_NODE_EXECUTABLE node)
if(TARGET node_interop_test)
  target_compile_definitions(node_interop_test PRIVATE
    RACER_LINK_NODE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/node"
    RACER_NODE_EXECUTABLE="${RACER_NODE_EXECUTABLE}")
  target_link_libraries(node_interop_test PRIVATE nlohmann_json::nlohmann_json)
endif()
if(TARGET transport_test)
  target_link_libraries(transport_test PRIVATE util)  # openpty
endif()
