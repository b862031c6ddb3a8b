# Python module `racer` (pybind11), written to <build>/python/ so that
#   PYTHONPATH=build/python python3 -c "import racer"
# works from the repository root. Tests: python/tests (pytest), run by ctest as python_tests.
pybind11_add_module(racer_python MODULE racer_module.cpp)
set_target_properties(racer_python PROPERTIES
  OUTPUT_NAME racer
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(racer_python PRIVATE racer::apps racer_build_options)
target_compile_definitions(racer_python PRIVATE
  RACER_SOURCE_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")

if(BUILD_TESTING)
  add_test(NAME python_tests
    COMMAND ${PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_tests PROPERTIES LABELS python
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;RACER_BINARY=$<TARGET_FILE:racer>;RACER_CONFIG_DIR=${PROJECT_SOURCE_DIR}/config;RACER_SAMPLE_DATASET_DIR=${PROJECT_SOURCE_DIR}/datasets/sample")
  if(RACER_SANITIZE)
    # An instrumented module needs its sanitizer runtime loaded first into the (uninstrumented)
    # interpreter. Leak checking stays off in this one process: CPython does not free its heap
    # at exit, so every run would report the interpreter's own allocations.
    # GCC ships ASan and UBSan as two shared runtimes; clang's shared ASan runtime holds both.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
      set(racer_sanitizer_runtimes libclang_rt.asan-${CMAKE_SYSTEM_PROCESSOR}.so)
    else()
      set(racer_sanitizer_runtimes libasan.so libubsan.so)
    endif()
    set(racer_preload "")
    foreach(runtime ${racer_sanitizer_runtimes})
      execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=${runtime}
        OUTPUT_VARIABLE runtime_path OUTPUT_STRIP_TRAILING_WHITESPACE)
      list(APPEND racer_preload ${runtime_path})
    endforeach()
    list(JOIN racer_preload ":" racer_preload)
    set_property(TEST python_tests APPEND PROPERTY ENVIRONMENT
      "LD_PRELOAD=${racer_preload}"
      "ASAN_OPTIONS=detect_leaks=0:halt_on_error=1")
  elseif(RACER_TSAN)
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libtsan.so
      OUTPUT_VARIABLE racer_libtsan OUTPUT_STRIP_TRAILING_WHITESPACE)
    set_property(TEST python_tests APPEND PROPERTY ENVIRONMENT "LD_PRELOAD=${racer_libtsan}")
  endif()
endif()
