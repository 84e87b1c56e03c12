# Telemetry read by independent implementations (docs/telemetry.md): the official MCAP TypeScript
# reader (@mcap/core) and Foxglove's WebSocket client (@foxglove/ws-protocol), installed from npm by
# scripts/setup.sh into tests/telemetry/node_modules.
set(SIM_TOML ${CMAKE_SOURCE_DIR}/firmware/config/sim.toml)
set(D ${CMAKE_CURRENT_SOURCE_DIR})
# The runs of `msvs run` keep the desk loop's 10 Hz: not under the sanitizers (the learned fusion
# alone takes 0.5 s a frame there). telemetry_sim, and the unit tests of the writer and the
# server, run in every host preset.
if(MSVS_SANITIZE STREQUAL "")
add_test(NAME telemetry_mcap COMMAND bash ${D}/run_mcap.sh $<TARGET_FILE:msvs> ${SIM_TOML} ${CMAKE_CURRENT_BINARY_DIR}/mcap term)
add_test(NAME telemetry_mcap_kill
         COMMAND bash ${D}/run_mcap.sh $<TARGET_FILE:msvs> ${SIM_TOML} ${CMAKE_CURRENT_BINARY_DIR}/mcap_kill kill)
add_test(NAME telemetry_live COMMAND node ${D}/check_live.mjs $<TARGET_FILE:msvs> ${SIM_TOML} ${CMAKE_CURRENT_BINARY_DIR}/live)
set_tests_properties(telemetry_mcap telemetry_mcap_kill telemetry_live PROPERTIES LABELS telemetry TIMEOUT 180
                     PASS_REGULAR_EXPRESSION "PASS" FAIL_REGULAR_EXPRESSION "FAIL")
endif()
add_test(NAME telemetry_sim
         COMMAND bash -c "set -e; rm -f sim.mcap; '$<TARGET_FILE:msvs>' sim --quiet --csv sim.csv --record sim.mcap; \
node '${D}/check_sim.mjs' sim.mcap sim.csv"
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(telemetry_sim PROPERTIES LABELS telemetry TIMEOUT 300 PASS_REGULAR_EXPRESSION "PASS"
                     FAIL_REGULAR_EXPRESSION "FAIL")
# The scripted checks fail on missing data (tests/cli/checks_fail_on_missing.sh), telemetry_sim's
# recording among their inputs.
add_test(NAME checks_fail_on_missing
         COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/checks_fail_on_missing.sh ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/checks ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(checks_fail_on_missing PROPERTIES LABELS telemetry DEPENDS telemetry_sim
                     PASS_REGULAR_EXPRESSION "PASS: every check fails on missing data")
if(TEST telemetry_live)
  # It asserts the loop's slips and overruns with a stalled client: alone, like the stress test.
  set_tests_properties(telemetry_live PROPERTIES RUN_SERIAL TRUE)
endif()
