# vcan hardware-in-the-loop: static programs that run inside a qemu VM booted with Debian's kernel
# (a host kernel may have no CAN), or natively where the host has vcan (run_hil.sh decides).
# (The emulated base, msvs-scout-emu, is a program of its own: tools/scout_emu.)
add_executable(test_hil_can test_hil_can.cpp)
target_link_libraries(test_hil_can PRIVATE msvs_drivers GTest::gtest_main msvs_warnings)
msvs_static_executable(test_hil_can)

add_executable(test_hil_loop test_hil_loop.cpp)
target_link_libraries(test_hil_loop PRIVATE msvs_drivers GTest::gtest_main msvs_warnings)
msvs_static_executable(test_hil_loop)

set(MSVS_HIL_CACHE "${CMAKE_SOURCE_DIR}/.cache/hil" CACHE PATH "Debian kernel for the HIL VM (scripts/fetch-kernel.sh)")
add_test(NAME hil_vcan
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_hil.sh ${CMAKE_CURRENT_BINARY_DIR} ${MSVS_HIL_CACHE}
                 $<TARGET_FILE:test_hil_can> $<TARGET_FILE:msvs-scout-emu>
                 $<TARGET_FILE:test_hil_loop> $<TARGET_FILE:msvs> ${CMAKE_CURRENT_SOURCE_DIR}/hil.toml)
# Not RUN_SERIAL: the guest runs on virtual time (vm_lib.sh, -icount), so a test beside it changes how
# long the VM takes, never what its closed loop sees. COST: the longest test, started first.
set_tests_properties(hil_vcan PROPERTIES LABELS hil TIMEOUT 1500 COST 10000)

# V4L2 capture against the kernel's vivid driver in the same VM (run_v4l2.sh).
add_executable(test_hil_v4l2 test_hil_v4l2.cpp)
target_link_libraries(test_hil_v4l2 PRIVATE msvs_drivers GTest::gtest_main msvs_warnings)
msvs_static_executable(test_hil_v4l2)
add_test(NAME hil_v4l2 COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_v4l2.sh ${CMAKE_CURRENT_BINARY_DIR}
                               ${MSVS_HIL_CACHE} $<TARGET_FILE:test_hil_v4l2>)
set_tests_properties(hil_v4l2 PROPERTIES LABELS "hil;camera" TIMEOUT 700 COST 8000)
