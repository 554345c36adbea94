cmake_minimum_required(VERSION 3.16)
project(ccr_msgs)

if(NOT CMAKE_C_STANDARD)
  set(CMAKE_C_STANDARD 99)
endif()
if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/MarkerArray.msg"
  "msg/TendonCommand.msg"
  "msg/ControllerState.msg"
  "msg/PlantState.msg"
  "msg/CommandApplied.msg"
  "msg/LoopTiming.msg"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

# The PyPI ros-jazzy-* wheels export their *__rosidl_generator_py targets with
# the include directories of the machine that built them
# (/opt/python/cp3XX-cp3XX/...), which do not exist here and make CMake refuse
# to generate. Drop only the entries that do not exist: on a real ROS 2
# install every entry exists, so this changes nothing there. Our own Python and
# NumPy include directories reach the compiler through rosidl_generator_py's
# own target, so nothing needs to be added back.
get_property(_ccr_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_tgt IN LISTS _ccr_imported)
  if(NOT _tgt MATCHES "__rosidl_generator_py$")
    continue()
  endif()
  get_target_property(_dirs ${_tgt} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_kept "")
  set(_dropped FALSE)
  foreach(_d IN LISTS _dirs)
    if(_d MATCHES "^\\$<" OR EXISTS "${_d}")
      list(APPEND _kept "${_d}")
    else()
      set(_dropped TRUE)
    endif()
  endforeach()
  if(_dropped)
    message(STATUS "ccr_msgs: dropping non-existent include dirs of ${_tgt}")
    set_target_properties(${_tgt} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
