# racer::apps: file loaders and the subcommands of the `racer` CLI; the executable is thin.
file(GLOB RACER_APPS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM RACER_APPS_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/main.cpp)
add_library(racer_apps ${RACER_APPS_SOURCES})
add_library(racer::apps ALIAS racer_apps)
target_include_directories(racer_apps PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_apps PUBLIC racer::core racer::planning yaml-cpp nlohmann_json::nlohmann_json
  CLI11::CLI11 PRIVATE racer_build_options)
target_compile_definitions(racer_apps PRIVATE
  RACER_SOURCE_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
foreach(module perception estimation control sim datasets runtime harness)
  if(TARGET racer::${module})
    target_link_libraries(racer_apps PUBLIC racer::${module})
  endif()
endforeach()

add_executable(racer src/main.cpp)
target_link_libraries(racer PRIVATE racer::apps racer_build_options)

# OpenCV for the edge code (depth PNG/TIFF decoding, plots); racer/apps/plot.h uses cv::Mat.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
target_include_directories(racer_apps SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(racer_apps PUBLIC ${OpenCV_LIBS})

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
target_sources(racer_apps PRIVATE ${RACER_VIEWER_ASSETS})
