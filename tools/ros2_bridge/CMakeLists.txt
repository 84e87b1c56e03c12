# msvs-ros2-bridge (docs/ros2-bridge.md): host, dynamic (Cyclone DDS is a shared library).
# The ROS 2 types: msg/<pkg>/msg/*.msg -> msg2dds_idl.py (Debian's rosidl parser) -> one IDL file in
# ROS 2's DDS form -> Cyclone's idlc (C). tests/ros2 feeds the same IDL to Fast DDS' fastddsgen.
if(CMAKE_CROSSCOMPILING)
  # The target's package (cyclonedds-dev:arm64), found outside the find root the toolchain sets.
  find_package(CycloneDDS REQUIRED CONFIG PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake NO_DEFAULT_PATH
               NO_CMAKE_FIND_ROOT_PATH)
else()
  find_package(CycloneDDS REQUIRED)
endif()
find_program(MSVS_IDLC idlc REQUIRED)
# Debian's interpreter, where python3-rosidl is installed (not a pyenv or venv python on PATH).
find_program(MSVS_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)

file(GLOB_RECURSE _msgs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg)
set(_gen ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(MSVS_ROS2_IDL ${_gen}/msvs_ros2_types.idl CACHE INTERNAL "the ROS 2 types in DDS IDL form")
add_custom_command(
  OUTPUT ${_gen}/msvs_ros2_types.idl
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_gen}
  COMMAND ${MSVS_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/msg2dds_idl.py ${_gen}/msvs_ros2_types.idl
          ${CMAKE_CURRENT_SOURCE_DIR}/msg
  DEPENDS ${_msgs} ${CMAKE_CURRENT_SOURCE_DIR}/msg2dds_idl.py
  COMMENT "ROS 2 .msg -> DDS IDL")
add_custom_command(
  OUTPUT ${_gen}/msvs_ros2_types.c ${_gen}/msvs_ros2_types.h
  COMMAND ${MSVS_IDLC} -l c -x final -o ${_gen} ${_gen}/msvs_ros2_types.idl
  DEPENDS ${_gen}/msvs_ros2_types.idl
  COMMENT "idlc: DDS IDL -> C")
add_custom_target(msvs_ros2_idl DEPENDS ${_gen}/msvs_ros2_types.idl)

# The generated C types (no project warnings: idlc's code is not ours to fix).
add_library(msvs_ros2_types STATIC ${_gen}/msvs_ros2_types.c)
target_include_directories(msvs_ros2_types SYSTEM PUBLIC ${_gen})
target_link_libraries(msvs_ros2_types PUBLIC CycloneDDS::ddsc)

add_executable(msvs-ros2-bridge bridge_main.cpp ros2_bridge.cpp)
target_link_libraries(msvs-ros2-bridge PRIVATE msvs_ros2_types msvs_drivers msvs_cli11 msvs_warnings Threads::Threads)
include(GNUInstallDirs)
install(TARGETS msvs-ros2-bridge RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
set(MSVS_ROS2_BRIDGE_BIN "${CMAKE_INSTALL_FULL_BINDIR}/msvs-ros2-bridge")
configure_file(msvs-ros2-bridge.service.in ${CMAKE_CURRENT_BINARY_DIR}/msvs-ros2-bridge.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/msvs-ros2-bridge.service DESTINATION lib/systemd/system)
# The same unit pointing into the build tree, for `systemd-analyze verify` in tests/ros2.
file(READ msvs-ros2-bridge.service.in _unit)
string(REPLACE "@MSVS_ROS2_BRIDGE_BIN@" "$<TARGET_FILE:msvs-ros2-bridge>" _unit "${_unit}")
string(REPLACE "@MSVS_SYSCONF@" "/etc" _unit "${_unit}")
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/test-unit/msvs-ros2-bridge.service CONTENT "${_unit}")
