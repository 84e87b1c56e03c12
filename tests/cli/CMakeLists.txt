# End-to-end checks of the msvs command line: exit codes and messages of the contract.
# run_expect.cmake runs the program (through the cross emulator when there is one).
set(_emu "${CMAKE_CROSSCOMPILING_EMULATOR}")
set(_tmp ${CMAKE_CURRENT_BINARY_DIR}/tmp)
file(MAKE_DIRECTORY ${_tmp})
function(msvs_cli_test name rc regex)
  add_test(NAME cli_${name}
           COMMAND ${CMAKE_COMMAND} -DEMU=${_emu} -DRC=${rc} -DREGEX=${regex} -DWORKDIR=${_tmp}
                   "-DARGS=$<TARGET_FILE:msvs>;${ARGN}" -P ${CMAKE_CURRENT_SOURCE_DIR}/run_expect.cmake)
  set_tests_properties(cli_${name} PROPERTIES LABELS cli)
endfunction()

msvs_cli_test(version 0 "msvs [0-9.]+ .*arch=" --version)
msvs_cli_test(scene_write 0 "wrote .*scene.tif" scene --name rocks --seed 3 --size 64 --out ${_tmp}/scene.tif --preview ${_tmp}/scene.png)
msvs_cli_test(info_scene 0 "10 bands, 64 x 64" info ${_tmp}/scene.tif)
set_tests_properties(cli_info_scene PROPERTIES DEPENDS cli_scene_write)
msvs_cli_test(info_json 0 "\"sample_type\": \"float32\"" info ${_tmp}/scene.tif --json)
set_tests_properties(cli_info_json PROPERTIES DEPENDS cli_scene_write)
msvs_cli_test(info_missing 2 "no_such.tif: no such file" info ${_tmp}/no_such.tif)
msvs_cli_test(info_not_tiff 2 "not_a.tif: cannot open as TIFF" info ${CMAKE_CURRENT_SOURCE_DIR}/not_a.tif)
msvs_cli_test(scene_bad_family 2 "desert" scene --name desert --out ${_tmp}/x.tif)
msvs_cli_test(unknown_option 2 "--frobnicate" info --frobnicate x)
