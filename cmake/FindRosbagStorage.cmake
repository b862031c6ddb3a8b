# FindRosbagStorage: ROS1 bag reading without a ROS install, from Debian's librosbag-storage-dev
# and the message packages (libsensor-msgs-dev, libgeometry-msgs-dev, libnav-msgs-dev).
#
# Debian's rosbag_storage.pc requires a `pluginlib` pkg-config entry that does not exist, and
# rosbag/bag.h includes <pluginlib/class_loader.hpp>, which lives one directory down
# (/usr/include/pluginlib/pluginlib/...) as do its own includes from class_loader, rcutils,
# rcpputils and ament_index_cpp (ROS 2 layout <prefix>/include/<pkg>/<pkg>/). So this module
# finds headers and libraries itself and defines the imported target RosbagStorage::RosbagStorage.
#
# Result: RosbagStorage_FOUND and, when found, the target RosbagStorage::RosbagStorage.
include(FindPackageHandleStandardArgs)

find_path(RosbagStorage_INCLUDE_DIR rosbag/bag.h)
find_path(RosbagStorage_SENSOR_MSGS_DIR sensor_msgs/Image.h)
find_path(RosbagStorage_GEOMETRY_MSGS_DIR geometry_msgs/PoseStamped.h)
find_path(RosbagStorage_NAV_MSGS_DIR nav_msgs/Odometry.h)
set(_rosbag_dir_vars RosbagStorage_INCLUDE_DIR RosbagStorage_SENSOR_MSGS_DIR
  RosbagStorage_GEOMETRY_MSGS_DIR RosbagStorage_NAV_MSGS_DIR)
foreach(probe pluginlib/class_loader.hpp class_loader/class_loader.hpp rcutils/types.h
    rcpputils/filesystem_helper.hpp ament_index_cpp/get_package_prefix.hpp)
  string(REGEX REPLACE "/.*" "" pkg ${probe})
  find_path(RosbagStorage_${pkg}_DIR ${probe} PATH_SUFFIXES ${pkg})
  list(APPEND _rosbag_dir_vars RosbagStorage_${pkg}_DIR)
endforeach()

# What the inline code of rosbag/bag.h and the message headers calls; librosbag_storage brings
# its own dependencies (class_loader, roslz4, bz2, ...) through its DT_NEEDED entries.
set(_rosbag_lib_vars)
foreach(lib rosbag_storage roscpp_serialization rostime cpp_common console_bridge)
  find_library(RosbagStorage_${lib}_LIBRARY ${lib})
  list(APPEND _rosbag_lib_vars RosbagStorage_${lib}_LIBRARY)
endforeach()

find_package_handle_standard_args(RosbagStorage REQUIRED_VARS ${_rosbag_dir_vars} ${_rosbag_lib_vars})

if(RosbagStorage_FOUND AND NOT TARGET RosbagStorage::RosbagStorage)
  set(_dirs)
  foreach(var ${_rosbag_dir_vars})
    list(APPEND _dirs ${${var}})
  endforeach()
  list(REMOVE_DUPLICATES _dirs)
  set(_libs)
  foreach(var ${_rosbag_lib_vars})
    list(APPEND _libs ${${var}})
  endforeach()
  add_library(RosbagStorage::RosbagStorage INTERFACE IMPORTED)
  set_target_properties(RosbagStorage::RosbagStorage PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${_dirs}" INTERFACE_LINK_LIBRARIES "${_libs}")
endif()
mark_as_advanced(${_rosbag_dir_vars} ${_rosbag_lib_vars})
