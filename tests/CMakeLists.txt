# GoogleTest from Debian's sources (/usr/src/googletest) so host and cross builds use the same.
set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
set(BUILD_GMOCK ON CACHE BOOL "" FORCE)
add_subdirectory(/usr/src/googletest ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL SYSTEM)
include(GoogleTest)

set(MSVS_DATA_DIR "${CMAKE_SOURCE_DIR}/.cache/data" CACHE PATH "Fetched third-party data (scripts/fetch-data.sh)")

# A GoogleTest executable of the current tier (MSVS_TEST_TIER: unit or component, its ctest label).
function(msvs_unit_test name)
  if(NOT MSVS_TEST_TIER)
    set(MSVS_TEST_TIER unit)
  endif()
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main GTest::gmock msvs_warnings)
  target_compile_definitions(${name} PRIVATE MSVS_DATA_DIR="${MSVS_DATA_DIR}"
                             MSVS_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
  if(MSVS_STATIC_TESTS)
    msvs_static_executable(${name})
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES LABELS ${MSVS_TEST_TIER})
endfunction()

file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
if(MSVS_FUZZ)
  add_subdirectory(fuzz)
endif()
# Tiers: unit/<layer>, component, cli (the binaries' command lines), telemetry (read by npm's
# MCAP and Foxglove clients), ros2 (the bridge against Cyclone DDS and Fast DDS peers), hil (the VM),
# stress, soak, fuzz, camera (docs/testing.md).
add_subdirectory(unit)
add_subdirectory(component)
add_subdirectory(cli)
if(NOT CMAKE_CROSSCOMPILING)
  add_subdirectory(telemetry)
endif()
if(TARGET msvs-ros2-bridge)
  add_subdirectory(ros2)
endif()
if(MSVS_HIL)
  add_subdirectory(hil)
  add_subdirectory(systemd)
endif()
if(MSVS_HAVE_ARAVIS)
  add_executable(shm_camera_check camera/shm_camera_check.cpp)
  target_link_libraries(shm_camera_check PRIVATE msvs_drivers msvs_warnings)
  msvs_static_executable(shm_camera_check)
  add_test(NAME camera_aravis_bridge COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/camera/aravis_bridge.sh
                                             $<TARGET_FILE:msvs-aravis-bridge> $<TARGET_FILE:shm_camera_check>)
  set_tests_properties(camera_aravis_bridge PROPERTIES LABELS camera TIMEOUT 120)
endif()

if(NOT CMAKE_CROSSCOMPILING AND MSVS_SANITIZE STREQUAL "")
  add_subdirectory(soak)
endif()

# The look-at benchmark as a Slurm job array on a one-node cluster brought up by the test itself
# (tests/slurm/run_slurm.sh; Debian's slurmctld, slurmd, slurm-client and munge): 449 s in a CI run on 2 cores.
find_program(SLURMCTLD slurmctld PATHS /usr/sbin)
if(TARGET msvs-lab AND SLURMCTLD AND NOT CMAKE_CROSSCOMPILING AND MSVS_SANITIZE STREQUAL "")
  add_test(NAME slurm_lookat COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm/run_slurm.sh ${PROJECT_SOURCE_DIR}
                                     $<TARGET_FILE:msvs-lab> ${CMAKE_CURRENT_BINARY_DIR}/slurm)
  set_tests_properties(slurm_lookat PROPERTIES LABELS slurm TIMEOUT 1800 RUN_SERIAL TRUE
                                               PASS_REGULAR_EXPRESSION "PASS: [0-9]+ runs merged from 4 Slurm shards")
endif()

# The look-at benchmark's quick slice, checked by value (tests/lab/lookat_quick.sh): lb, clean, 24
# starts of the +-120 set; about 2 minutes on 2 cores.
if(TARGET msvs-lab AND NOT CMAKE_CROSSCOMPILING AND MSVS_SANITIZE STREQUAL "")
  add_test(NAME lookat_quick COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/lab/lookat_quick.sh $<TARGET_FILE:msvs-lab>
                                     ${CMAKE_CURRENT_BINARY_DIR}/lookat-quick)
  set_tests_properties(lookat_quick PROPERTIES LABELS lab TIMEOUT 900 PASS_REGULAR_EXPRESSION "PASS: look-at quick slice")
endif()

# The safety path under full load: fusion on every core and stress-ng on every CPU for 60 s
# (tests/stress/run_stress.sh). Serial: it loads the whole machine on purpose.
if(NOT CMAKE_CROSSCOMPILING AND MSVS_SANITIZE STREQUAL "")
  add_test(NAME stress_safety_path COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/stress/run_stress.sh $<TARGET_FILE:msvs>
                                           ${CMAKE_CURRENT_BINARY_DIR}/stress 60)
  set_tests_properties(stress_safety_path PROPERTIES LABELS stress TIMEOUT 300 RUN_SERIAL TRUE)
endif()

# Structure: no function outside tests/ longer than 120 lines (docs/architecture.md).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME structure_function_length COMMAND ${Python3_EXECUTABLE}
                                                  ${PROJECT_SOURCE_DIR}/scripts/check_function_length.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(structure_function_length PROPERTIES LABELS structure PASS_REGULAR_EXPRESSION "none over 120")
endif()
# Style: every C++ source as .clang-format lays it out (scripts/check_format.sh names the others).
find_program(CLANG_FORMAT clang-format)
if(CLANG_FORMAT AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME structure_clang_format COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_format.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(structure_clang_format PROPERTIES LABELS structure PASS_REGULAR_EXPRESSION "files formatted")
endif()
