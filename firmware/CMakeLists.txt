# The firmware: one statically linked executable. No OpenCV, no LibTorch.
find_package(Git QUIET)
set(MSVS_GIT_REV "unknown")
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                  OUTPUT_VARIABLE MSVS_GIT_REV OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/msvs_version.hpp @ONLY)

add_library(msvs_app STATIC commands.cpp compose.cpp can_worker.cpp camera_worker.cpp health.cpp sim_runner.cpp fusion_factory.cpp encoder_bench.cpp config.cpp servo_loop.cpp console.cpp run.cpp thread_class.cpp console_verbs.cpp reference_store.cpp)
target_include_directories(msvs_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(msvs_app PUBLIC msvs_drivers msvs_control msvs_fusion msvs_models msvs_cli11 Threads::Threads PRIVATE msvs_warnings msvs_toml)

add_executable(msvs main.cpp)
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
