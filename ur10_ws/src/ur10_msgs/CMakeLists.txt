cmake_minimum_required(VERSION 3.21)
project(ur10_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ControllerState.msg"
  "msg/MotionPrimitive.msg"
  "action/ExecuteMotion.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs action_msgs
)

# The message packages of ROS 2's Python wheels export CMake targets that name the Python
# include folder of the machine that built them, absent elsewhere; a missing include folder
# of an imported target is a CMake error, so such folders are dropped here. On a stock ROS
# install every folder exists and nothing changes.
get_property(_ur10_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _ur10_imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs)
    set(_kept)
    foreach(_dir IN LISTS _dirs)
      if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
