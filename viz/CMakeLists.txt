# racer::viz: what people look at: the run figure (axes, ticks, legend, colour bar; OpenCV)
# and the self-contained 3-D run viewer page (three.js bundled at build time).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
add_library(racer_viz src/figure.cpp src/viewer.cpp)
add_library(racer::viz ALIAS racer_viz)
target_include_directories(racer_viz PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_include_directories(racer_viz SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(racer_viz PUBLIC racer::core nlohmann_json::nlohmann_json ${OpenCV_LIBS}
  PRIVATE racer_build_options)

# Run viewer (viewer.cpp): three.js from npm (viewer/package-lock.json) and viewer/viewer.js are
# embedded at build time into a generated source; without npm the viewer reports that three.js
# is missing and its test skips.
find_program(RACER_NPM npm)
set(RACER_VIEWER_BUILD_DIR ${PROJECT_BINARY_DIR}/viewer)
set(RACER_VIEWER_ASSETS ${RACER_VIEWER_BUILD_DIR}/viewer_assets.cpp)
add_custom_command(OUTPUT ${RACER_VIEWER_ASSETS}
  COMMAND ${CMAKE_COMMAND} -DNPM=${RACER_NPM} -DNPM_DIR=${RACER_VIEWER_BUILD_DIR}
    -DVIEWER_SOURCE_DIR=${PROJECT_SOURCE_DIR}/viewer -DOUT=${RACER_VIEWER_ASSETS}
    -P ${PROJECT_SOURCE_DIR}/cmake/ViewerAssets.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/viewer/viewer.js ${PROJECT_SOURCE_DIR}/viewer/package-lock.json
    ${PROJECT_SOURCE_DIR}/cmake/ViewerAssets.cmake
  COMMENT "Embedding three.js and viewer/viewer.js into the run viewer")
target_sources(racer_viz PRIVATE ${RACER_VIEWER_ASSETS})
