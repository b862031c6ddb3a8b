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
option(RACER_TSAN "Build with ThreadSanitizer (separate tree, see scripts/test_sanitize.sh)" OFF)
option(RACER_FUZZ "Build the libFuzzer harnesses of fuzz/ (clang only, separate tree)" OFF)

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
if(RACER_TSAN)
  target_compile_options(racer_build_options INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(racer_build_options INTERFACE -fsanitize=thread)
endif()
if(RACER_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RACER_FUZZ needs clang (CC=clang CXX=clang++)")
  endif()
  target_compile_options(racer_build_options INTERFACE
    -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  target_link_options(racer_build_options INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(core)
add_subdirectory(planning)
foreach(module perception estimation control sim datasets runtime harness link viz io)
  add_subdirectory(${module})
endforeach()
add_subdirectory(apps)
if(RACER_FUZZ)
  add_subdirectory(fuzz)
endif()

if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(RACER_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

# Installable CMake package (cmake/RacerInstall.cmake; each module adds its own target).
include(cmake/RacerInstall.cmake)
include(CMakePackageConfigHelpers)
set(RACER_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/racer)
install(TARGETS racer_build_options EXPORT racerTargets)
install(EXPORT racerTargets NAMESPACE racer:: DESTINATION ${RACER_CMAKE_DIR})
get_directory_property(RosbagStorage_FOUND DIRECTORY datasets DEFINITION RosbagStorage_FOUND)
get_directory_property(OpenNI2_FOUND DIRECTORY datasets DEFINITION OpenNI2_FOUND)
foreach(flag BUILD_SHARED_LIBS RosbagStorage_FOUND OpenNI2_FOUND)
  if(${flag})
    set(${flag} TRUE)
  else()
    set(${flag} FALSE)
  endif()
endforeach()
configure_package_config_file(cmake/racerConfig.cmake.in
  ${PROJECT_BINARY_DIR}/racerConfig.cmake INSTALL_DESTINATION ${RACER_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/racerConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/racerConfig.cmake
  ${PROJECT_BINARY_DIR}/racerConfigVersion.cmake cmake/FindRosbagStorage.cmake
  DESTINATION ${RACER_CMAKE_DIR})

# Python bindings (python/): on by default when Debian's pybind11 is found. The system
# interpreter is the one Debian's python3-numpy / python3-pytest belong to.
if(NOT DEFINED PYTHON_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter for the bindings")
endif()
find_package(pybind11 CONFIG QUIET)
option(RACER_PYTHON "Build the Python module racer into build/python/" ${pybind11_FOUND})
if(RACER_PYTHON)
  find_package(pybind11 CONFIG REQUIRED)
  # The extension module links the static racer libraries: every one of them (whichever
  # modules exist) is compiled position-independent.
  get_directory_property(racer_subdirs SUBDIRECTORIES)
  foreach(dir ${racer_subdirs})
    get_directory_property(dir_targets DIRECTORY ${dir} BUILDSYSTEM_TARGETS)
    foreach(target ${dir_targets})
      get_target_property(target_type ${target} TYPE)
      if(target_type STREQUAL "STATIC_LIBRARY")
        set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
      endif()
    endforeach()
  endforeach()
  add_subdirectory(python)
endif()
