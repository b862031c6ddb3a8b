cmake_minimum_required(VERSION 3.18)
# C is enabled because Debian bookworm's PCLConfig.cmake fails at generate time without it.
project(racer VERSION 0.1.0 LANGUAGES C CXX)

include(CTest)  # defines BUILD_TESTING (ON by default)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(RACER_BUILD_BENCHMARKS "Build Google Benchmark programs under bench/" ON)
option(RACER_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)

# Common warnings/sanitiser settings, applied per target (no global flags).
add_library(racer_build_options INTERFACE)
target_compile_features(racer_build_options INTERFACE cxx_std_17)
target_compile_options(racer_build_options INTERFACE -Wall -Wextra -Wno-unused-parameter)
if(RACER_SANITIZE)
  target_compile_options(racer_build_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(racer_build_options INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(core)
add_subdirectory(planning)
foreach(module perception estimation control sim datasets runtime harness)
  add_subdirectory(${module})
endforeach()
add_subdirectory(apps)

if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(RACER_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
add_subdirectory(link)
