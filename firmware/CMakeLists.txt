# The firmware: one statically linked executable. No OpenCV, no LibTorch.
find_package(Git QUIET)
set(MSVS_GIT_REV "unknown")
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                  OUTPUT_VARIABLE MSVS_GIT_REV OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/msvs_version.hpp @ONLY)

add_library(msvs_app STATIC commands.cpp sim_runner.cpp fusion_factory.cpp encoder_bench.cpp config.cpp servo_loop.cpp console.cpp run.cpp)
target_include_directories(msvs_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(msvs_app PUBLIC msvs_drivers msvs_control msvs_fusion msvs_models msvs_cli11 Threads::Threads PRIVATE msvs_warnings msvs_toml)

add_executable(msvs main.cpp)
target_link_libraries(msvs PRIVATE msvs_app msvs_warnings)
msvs_static_executable(msvs)
if(NOT MSVS_SANITIZE)
  target_compile_definitions(msvs_app PRIVATE MSVS_STATIC_BUILD)
endif()
install(TARGETS msvs RUNTIME DESTINATION bin)

if(MSVS_HOST_TOOLS AND NOT CMAKE_CROSSCOMPILING)
  add_subdirectory(host)
endif()
