# The firmware: one statically linked executable. No OpenCV, no LibTorch.
find_package(Git QUIET)
set(MSVS_GIT_REV "unknown")
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                  OUTPUT_VARIABLE MSVS_GIT_REV OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/msvs_version.hpp @ONLY)

# The folders (docs/architecture.md):
#   app      the command line: main, the subcommands, msvs run and msvs sim, the encoder bench
#   compose  the one place that builds the object graph from the config (run and sim use it)
#   loop     the servo loop: state machine, stages, the rings it hands data out through
#   runtime  the threads around it: CAN worker, camera worker, scheduling classes, reference store
#   console  the serial debug console and its verb table
#   config   the configuration schema (config.cpp) and the shipped configurations (*.toml)
#   service  systemd: the health/watchdog monitor and the unit files
set(MSVS_APP_DIRS app compose loop runtime console config service)
add_library(msvs_app STATIC
  app/commands.cpp app/run.cpp app/sim_runner.cpp app/encoder_bench.cpp
  compose/compose.cpp compose/fusion_factory.cpp
  loop/servo_loop.cpp
  runtime/can_worker.cpp runtime/camera_worker.cpp runtime/thread_class.cpp runtime/reference_store.cpp runtime/telemetry.cpp
  runtime/bridge_server.cpp
  console/console.cpp console/console_verbs.cpp
  config/config.cpp
  service/health.cpp)
list(TRANSFORM MSVS_APP_DIRS PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
target_include_directories(msvs_app PUBLIC ${MSVS_APP_DIRS} ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(msvs_app PUBLIC msvs_drivers msvs_control msvs_fusion msvs_models msvs_cli11 Threads::Threads PRIVATE msvs_warnings msvs_toml)

add_executable(msvs app/main.cpp)
target_link_libraries(msvs PRIVATE msvs_app msvs_warnings)
msvs_static_executable(msvs)
if(NOT MSVS_SANITIZE)
  target_compile_definitions(msvs_app PRIVATE MSVS_STATIC_BUILD)
endif()
include(GNUInstallDirs)
install(TARGETS msvs RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The robot service: unit files, the default config (README "Run it on a robot").
set(MSVS_BIN "${CMAKE_INSTALL_FULL_BINDIR}/msvs")
set(MSVS_BRIDGE_BIN "${CMAKE_INSTALL_FULL_BINDIR}/msvs-aravis-bridge")
set(MSVS_CONFIG "${CMAKE_INSTALL_FULL_SYSCONFDIR}/msvs/msvs.toml")
set(MSVS_SYSCONF "${CMAKE_INSTALL_FULL_SYSCONFDIR}")
configure_file(service/msvs.service.in ${CMAKE_CURRENT_BINARY_DIR}/msvs.service @ONLY)
configure_file(service/msvs-camera.service.in ${CMAKE_CURRENT_BINARY_DIR}/msvs-camera.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/msvs.service DESTINATION lib/systemd/system)
install(FILES config/msvs.toml DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/msvs)
# (msvs-aravis-bridge and its msvs-camera.service are installed by tools/aravis_bridge.)
# The same unit pointing into the build tree, for `systemd-analyze verify` in the tests.
set(MSVS_BIN "$<TARGET_FILE:msvs>")
file(READ service/msvs.service.in MSVS_UNIT_TEMPLATE)
string(REPLACE "@MSVS_CONFIG@" "${CMAKE_CURRENT_SOURCE_DIR}/config/msvs.toml" MSVS_UNIT_TEST "${MSVS_UNIT_TEMPLATE}")
string(REPLACE "@MSVS_BIN@" "$<TARGET_FILE:msvs>" MSVS_UNIT_TEST "${MSVS_UNIT_TEST}")
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/test-unit/msvs.service CONTENT "${MSVS_UNIT_TEST}")
