# Install rules of the racer CMake package (racerConfig.cmake, racer::<module> targets).
#
# Each library folder ends its CMakeLists.txt with one line:
#   racer_install_module(racer_<module>)
# which exports the target as racer::<module>. The top-level CMakeLists.txt writes the package
# files (racerConfig.cmake, racerConfigVersion.cmake, racerTargets.cmake) after all modules.
include_guard(GLOBAL)
include(GNUInstallDirs)

function(racer_install_module target)
  string(REGEX REPLACE "^racer_" "" module ${target})
  # Position-independent objects so that static archives can go into the Python extension
  # module (python/) as well as into executables.
  set_target_properties(${target} PROPERTIES
    POSITION_INDEPENDENT_CODE ON
    EXPORT_NAME ${module}
    OUTPUT_NAME racer_${module}
    INSTALL_RPATH "$ORIGIN")
  target_include_directories(${target} PUBLIC $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  install(TARGETS ${target} EXPORT racerTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
    INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  set_property(GLOBAL APPEND PROPERTY RACER_EXPORTED_MODULES ${module})
endfunction()
