# The robot service under a real systemd in a VM (run_systemd.sh): msvs installed by cmake --install
# into a Debian 12 root file system with systemd (scripts/build-vm-rootfs.sh), checked through
# systemctl: READY only with every thread making progress, the status text, the watchdog, a crash,
# stop, a bad config, the hardened unit on vcan0 and the camera ring, the security score.
add_test(NAME systemd_vm
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_systemd.sh ${CMAKE_BINARY_DIR} ${MSVS_HIL_CACHE}
                 $<TARGET_FILE:msvs-scout-emu>)
# Not RUN_SERIAL: the guest runs on virtual time (tests/hil/vm_lib.sh); COST starts it early.
set_tests_properties(systemd_vm PROPERTIES LABELS "hil;systemd" TIMEOUT 1800 COST 9000
                     PASS_REGULAR_EXPRESSION "the VM reported 0 failed checks")
