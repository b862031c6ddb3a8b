# racer::apps: the subcommands of the `racer` CLI (arguments -> configuration -> runtime or
# harness -> JSON, CSV, plots); the executable is thin.
file(GLOB RACER_APPS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM RACER_APPS_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/main.cpp)
add_library(racer_apps ${RACER_APPS_SOURCES})
add_library(racer::apps ALIAS racer_apps)
target_include_directories(racer_apps PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(racer_apps PUBLIC racer::core racer::planning yaml-cpp nlohmann_json::nlohmann_json
  CLI11::CLI11 PRIVATE racer_build_options)
foreach(module perception estimation control sim datasets runtime harness viz io link)
  if(TARGET racer::${module})
    target_link_libraries(racer_apps PUBLIC racer::${module})
  endif()
endforeach()

add_executable(racer src/main.cpp)
target_link_libraries(racer PRIVATE racer::apps racer_build_options)

# OpenCV for the edge code (depth PNG/TIFF decoding).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
target_include_directories(racer_apps SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(racer_apps PUBLIC ${OpenCV_LIBS})
