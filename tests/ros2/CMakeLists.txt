# The ROS 2 bridge on the DDS wire (docs/ros2-bridge.md): msvs run on firmware/config/sim.toml, the
# bridge process, and ROS 2 peers built from the bridge's own IDL: one on Cyclone DDS, one on Fast
# DDS (fastddsgen + libfastrtps), loopback only. RUN_SERIAL: they time the base's response.
set(MSVS_TEST_TIER ros2)
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
# Bad parameters are refused by name, before any DDS or link set-up.
add_test(NAME ros2_bridge_bad_param COMMAND msvs-ros2-bridge -p odom_frmae:=odom)
set_tests_properties(ros2_bridge_bad_param PROPERTIES LABELS ros2 PASS_REGULAR_EXPRESSION "-p odom_frmae: unknown parameter")
# The bridge comes up (a DDS participant on loopback, its writers and readers) and waits for msvs,
# naming why it cannot reach it; on aarch64 it runs under qemu-aarch64 with Debian's arm64 Cyclone DDS.
add_test(NAME ros2_bridge_waits_for_msvs
         COMMAND timeout -s INT 8 ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:msvs-ros2-bridge> --domain 71
                 --socket ${CMAKE_CURRENT_BINARY_DIR}/tmp/absent.sock)
set_tests_properties(ros2_bridge_waits_for_msvs PROPERTIES LABELS ros2 TIMEOUT 60
  ENVIRONMENT "CYCLONEDDS_URI=<CycloneDDS><Domain><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces></General></Domain></CycloneDDS>"
  PASS_REGULAR_EXPRESSION "waiting for msvs at [^\n]*absent.sock [(]No such file or directory[)].*stopped; link connects 0")
if(CMAKE_CROSSCOMPILING)
  return()  # the peers below spawn msvs and the bridge as host processes
endif()
set(_ros2_defs MSVS_BIN="$<TARGET_FILE:msvs>" MSVS_ROS2_BRIDGE_BIN="$<TARGET_FILE:msvs-ros2-bridge>"
               MSVS_SIM_TOML="${PROJECT_SOURCE_DIR}/firmware/config/sim.toml")

add_executable(test_ros2_cyclone test_ros2_cyclone.cpp)
target_link_libraries(test_ros2_cyclone PRIVATE GTest::gtest_main msvs_ros2_types msvs_warnings)
target_compile_definitions(test_ros2_cyclone PRIVATE ${_ros2_defs} MSVS_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
add_dependencies(test_ros2_cyclone msvs msvs-ros2-bridge)

# The Fast DDS peer's types: fastddsgen (Java) on the same generated IDL.
find_package(fastcdr REQUIRED)
find_package(fastrtps REQUIRED)
find_program(MSVS_FASTDDSGEN fastddsgen REQUIRED)
set(_fgen ${CMAKE_CURRENT_BINARY_DIR}/fastdds_gen)
add_custom_command(
  OUTPUT ${_fgen}/msvs_ros2_types.cxx ${_fgen}/msvs_ros2_typesPubSubTypes.cxx
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_fgen}
  COMMAND ${MSVS_FASTDDSGEN} -replace -d ${_fgen} ${MSVS_ROS2_IDL} > ${_fgen}/fastddsgen.log
  DEPENDS ${MSVS_ROS2_IDL} msvs_ros2_idl
  COMMENT "fastddsgen: DDS IDL -> Fast DDS C++")
add_library(msvs_ros2_types_fastdds STATIC ${_fgen}/msvs_ros2_types.cxx ${_fgen}/msvs_ros2_typesPubSubTypes.cxx)
target_include_directories(msvs_ros2_types_fastdds SYSTEM PUBLIC ${_fgen})
target_link_libraries(msvs_ros2_types_fastdds PUBLIC fastrtps fastcdr)
add_executable(test_ros2_fastdds test_ros2_fastdds.cpp)
target_link_libraries(test_ros2_fastdds PRIVATE GTest::gtest_main msvs_ros2_types_fastdds msvs_warnings)
target_compile_definitions(test_ros2_fastdds PRIVATE ${_ros2_defs} MSVS_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
add_dependencies(test_ros2_fastdds msvs msvs-ros2-bridge)

foreach(t test_ros2_cyclone test_ros2_fastdds)
  gtest_discover_tests(${t} DISCOVERY_TIMEOUT 120 PROPERTIES LABELS ros2 RUN_SERIAL TRUE TIMEOUT 120)
endforeach()

find_program(SYSTEMD_ANALYZE systemd-analyze)
if(SYSTEMD_ANALYZE)
  add_test(NAME ros2_bridge_unit_verify
           COMMAND ${SYSTEMD_ANALYZE} verify ${CMAKE_BINARY_DIR}/tools/ros2_bridge/test-unit/msvs-ros2-bridge.service)
  set_tests_properties(ros2_bridge_unit_verify PROPERTIES LABELS ros2)
endif()
