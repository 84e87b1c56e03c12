cmake_minimum_required(VERSION 3.25)
project(msvs VERSION 0.1.0 LANGUAGES C CXX)

# Folders are the architecture (docs/architecture.md): hal <- {control, fusion} <- drivers <- firmware,
# and tools/ (every host program) on top. control/ and fusion/ never link drivers/.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(MSVS_WERROR "Treat warnings as errors" ON)
option(MSVS_BUILD_TESTS "Build the unit and CLI tests" ON)
set(MSVS_SANITIZE "" CACHE STRING "Sanitizers, e.g. address,undefined")
# Every executable of a cross build is static so qemu-aarch64-static runs it without a sysroot.
if(CMAKE_CROSSCOMPILING)
  set(_static_default ON)
else()
  set(_static_default OFF)
endif()
option(MSVS_STATIC_TESTS "Link test executables statically" ${_static_default})
# HIL: static CAN test programs booted in a qemu VM with vcan (host x86-64 builds without sanitizers).
if(NOT CMAKE_CROSSCOMPILING AND MSVS_SANITIZE STREQUAL "" AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(_hil_default ON)
else()
  set(_hil_default OFF)
endif()
option(MSVS_HIL "Build the vcan hardware-in-the-loop tests (label hil)" ${_hil_default})
option(MSVS_ROS2_BRIDGE "Build msvs-ros2-bridge and its DDS tests (host builds without sanitizers)" ON)
option(MSVS_HOST_TOOLS "Build msvs-lab / msvs-bench / msvs-train when their libraries exist" ON)
# libFuzzer targets (tests/fuzz; preset fuzz): every library built with coverage instrumentation.
option(MSVS_FUZZ "Build the libFuzzer targets (clang)" OFF)
if(MSVS_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(Warnings)
include(Deps)

if(MSVS_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(hal)
add_subdirectory(control)
add_subdirectory(fusion)
add_subdirectory(drivers)
add_subdirectory(firmware)
add_subdirectory(tools)

include(LayerCheck)
msvs_check_pure_folder(control)
msvs_check_pure_folder(fusion)
msvs_check_no_foreign_sources()
foreach(t msvs msvs_app msvs_control msvs_fusion msvs_drivers msvs_hal msvs-scout-emu)
  if(TARGET ${t})
    msvs_check_no_host_libs(${t})
  endif()
endforeach()

if(MSVS_BUILD_TESTS)
  add_subdirectory(tests)
endif()
