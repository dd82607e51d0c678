# rosidl build of tf2_msgs (TFMessage only) for a venv whose ROS wheels lack it.
# Driven by scripts/build_msgs.sh (build dir outside the source tree, installed into the venv).
cmake_minimum_required(VERSION 3.22)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

# The pip wheels' exported CMake targets carry include dirs of the machine they were built on
# (/opt/python/...). Drop those and use this venv's Python and NumPy headers instead.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
function(exo_fix_imported_includes)
  get_property(_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_t IN LISTS _targets)
    get_target_property(_dirs ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_kept "")
    set(_dropped FALSE)
    foreach(_d IN LISTS _dirs)
      if(_d MATCHES "^/opt/python")
        set(_dropped TRUE)
      else()
        list(APPEND _kept "${_d}")
      endif()
    endforeach()
    if(_dropped)
      list(APPEND _kept ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endforeach()
endfunction()
exo_fix_imported_includes()

file(GLOB _msg_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS
  "${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg")
list(SORT _msg_files)
if(NOT _msg_files)
  message(FATAL_ERROR "no .msg files in ${CMAKE_CURRENT_SOURCE_DIR}/msg")
endif()

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_msg_files}
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
