# Component tests: several real modules together on simulated inputs (the DVS law and the
# registration on rendered scenes, the planar tracker, the whole servo loop on the wall world and
# the simulated base, msvs run as a process with its console and sd_notify).
set(MSVS_TEST_TIER component)
msvs_unit_test(test_dvs test_dvs.cpp)
target_link_libraries(test_dvs PRIVATE msvs_drivers msvs_control msvs_fusion)
msvs_unit_test(test_registration test_registration.cpp)
target_link_libraries(test_registration PRIVATE msvs_control msvs_drivers msvs_fusion)
msvs_unit_test(test_planar_tracker test_planar_tracker.cpp)
target_link_libraries(test_planar_tracker PRIVATE msvs_app)
msvs_unit_test(test_servo_loop test_servo_loop.cpp)
target_link_libraries(test_servo_loop PRIVATE msvs_app)
# The file replaces the global operator new/delete with malloc/free (to count allocations); once
# inlined (-O1 and up) GCC 12 reports free() on memory from "new" (a false positive of
# -Wmismatched-new-delete with replaced operators).
target_compile_options(test_servo_loop PRIVATE -Wno-mismatched-new-delete)
if(NOT CMAKE_CROSSCOMPILING)
  msvs_unit_test(test_run_service test_run_service.cpp)
  target_compile_definitions(test_run_service PRIVATE MSVS_BIN="$<TARGET_FILE:msvs>")
  add_dependencies(test_run_service msvs)
endif()
if(NOT CMAKE_CROSSCOMPILING)
  msvs_unit_test(test_bridge_link test_bridge_link.cpp)
  target_link_libraries(test_bridge_link PRIVATE msvs_drivers)
  target_compile_definitions(test_bridge_link PRIVATE MSVS_BIN="$<TARGET_FILE:msvs>")
  add_dependencies(test_bridge_link msvs)
endif()
msvs_unit_test(test_illumination test_illumination.cpp)
target_link_libraries(test_illumination PRIVATE msvs_drivers msvs_control msvs_fusion)
