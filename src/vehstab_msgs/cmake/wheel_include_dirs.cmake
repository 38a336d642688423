# Work-around for ROS 2 installed from PyPI wheels (README, "How the build works"), shared by
# vehstab_msgs and the test-only interface packages of test/interfaces/ (which include it by its
# path in the repository): include() it right after rosidl_generate_interfaces().
#
# The message wheels export `<pkg>::<pkg>__rosidl_generator_py` targets whose
# INTERFACE_INCLUDE_DIRECTORIES name the Python and numpy include directories of the image the
# wheels were built in (/opt/python/cp311-cp311/...). CMake refuses to generate a build that uses a
# target with a non-existent include directory, so any package depending on std_msgs fails. For each
# such imported target, and only if it lists an include directory that does not exist here, drop
# the missing entries and add this interpreter's Python and numpy include directories. On a normal
# ROS 2 install every listed directory exists, nothing matches and this file changes nothing.
# It runs after rosidl_generate_interfaces() so that it also sees the targets imported there;
# target properties are only read when the build system is generated, at the end of configuration.
get_directory_property(_vehstab_imported IMPORTED_TARGETS)
foreach(_target IN LISTS _vehstab_imported)
  if(NOT _target MATCHES "__rosidl_generator_py$")
    continue()
  endif()
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_kept)
  set(_missing)
  foreach(_dir IN LISTS _dirs)
    if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")  # generator expressions are kept as they are
      list(APPEND _kept "${_dir}")
    else()
      list(APPEND _missing "${_dir}")
    endif()
  endforeach()
  if(_missing)
    if(NOT Python3_NumPy_INCLUDE_DIRS)
      find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
    endif()
    list(APPEND _kept ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    list(REMOVE_DUPLICATES _kept)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    message(STATUS "${PROJECT_NAME}: ${_target}: replaced missing include directories "
      "'${_missing}' with '${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}'")
  endif()
endforeach()
