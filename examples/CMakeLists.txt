# A project that uses an installed racer (outside the racer source tree):
#   cmake -S examples -B build-example -DCMAKE_PREFIX_PATH=<racer install prefix>
#   cmake --build build-example && build-example/plan_and_detect DEPTH.png
cmake_minimum_required(VERSION 3.18)
project(racer_example LANGUAGES CXX)

find_package(racer 0.1 REQUIRED)

add_executable(plan_and_detect plan_and_detect.cpp)
# racer::datasets for the depth PNG (16-bit units -> metres); OpenCV comes with it.
target_link_libraries(plan_and_detect PRIVATE racer::planning racer::perception racer::datasets)
target_compile_features(plan_and_detect PRIVATE cxx_std_17)
