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
msvs_cli_test(scene_write 0 "wrote .*scene.tif: scene rocks seed 3, 10 bands, 64x64" scene --name rocks --seed 3 --size 64 --out ${_tmp}/scene.tif --preview ${_tmp}/scene.png)
msvs_cli_test(info_scene 0 "10 bands, 64 x 64" info ${_tmp}/scene.tif)
set_tests_properties(cli_info_scene PROPERTIES DEPENDS cli_scene_write)
msvs_cli_test(info_json 0 "\"sample_type\": \"float32\"" info ${_tmp}/scene.tif --json)
set_tests_properties(cli_info_json PROPERTIES DEPENDS cli_scene_write)
msvs_cli_test(info_missing 2 "no_such.tif: no such file" info ${_tmp}/no_such.tif)
msvs_cli_test(info_not_tiff 2 "not_a.tif: cannot open as TIFF" info ${CMAKE_CURRENT_SOURCE_DIR}/not_a.tif)
msvs_cli_test(scene_bad_family 2 "desert" scene --name desert --out ${_tmp}/x.tif)
msvs_cli_test(unknown_option 2 "--frobnicate" info --frobnicate x)

# Simulated servoing (issue: DVS targets). The visp scenario needs Debian's visp-images-data.
function(msvs_sim_test name rc)
  cmake_parse_arguments(S "" "MAX_ITERS;MAX_T_MM;MAX_R_DEG" "ARGS" ${ARGN})
  set(defs)
  foreach(k MAX_ITERS MAX_T_MM MAX_R_DEG)
    if(DEFINED S_${k})
      list(APPEND defs -D${k}=${S_${k}})
    endif()
  endforeach()
  add_test(NAME sim_${name}
           COMMAND ${CMAKE_COMMAND} -DEMU=${_emu} -DEXPECT_RC=${rc} -DWORKDIR=${_tmp} -DJSON=${_tmp}/sim_${name}.json
                   ${defs} "-DARGS=$<TARGET_FILE:msvs>;sim;${S_ARGS}" -P ${CMAKE_CURRENT_SOURCE_DIR}/sim_check.cmake)
  set_tests_properties(sim_${name} PROPERTIES LABELS sim)
endfunction()

# ViSP's own example: ViSP 3.5 needs ~252 iterations to 0.19 mm / 0.011 deg; msvs at most 60 (the
# large-displacement issue's bound; registration, tracking, then DVS) and 0.2 mm / 0.01 deg.
msvs_sim_test(visp 0 MAX_ITERS 60 MAX_T_MM 0.2 MAX_R_DEG 0.01 ARGS --scenario visp --fusion ps)
# ViSP's law reproduced with msvs' parts (L at desired, lambda dt 1.2, mu 1e-4): ViSP's count.
msvs_sim_test(visp_law_visp 0 MAX_ITERS 300 MAX_T_MM 0.5 MAX_R_DEG 0.03 ARGS --scenario visp --law visp --fusion ps)
# Every scene family and hand-made fusion converges from a moderate displacement (clean).
foreach(family vehicle forest rocks field)
  foreach(f ps mean pca)
    msvs_sim_test(${family}_${f} 0 MAX_ITERS 300 MAX_T_MM 1.0 MAX_R_DEG 0.1
                  ARGS --scene ${family} --fusion ${f} --init "0.06 -0.04 0.06 -3 -4 7")
  endforeach()
endforeach()
# A run that cannot reach its goal exits 1.
msvs_sim_test(not_converged 1 ARGS --scenario visp --fusion ps --max-iters 5)
# Illumination (docs/illumination.md): the reference under 6500 K, the run at half the exposure or
# under a shadow over 30 % of the plane. Brightness constancy fails to converge; the normalised law
# absorbs the exposure, the local gain field the shadow. A bad light spec is named.
# Host release only (50 s each under the sanitizers or qemu; test_illumination covers the code there).
if(MSVS_SANITIZE STREQUAL "" AND NOT CMAKE_CROSSCOMPILING)
  msvs_sim_test(illum_exposure_plain 1 ARGS --illum-ref 6500K --illum 6500K,exposure=0.5)
  msvs_sim_test(illum_exposure_normalised 0 MAX_T_MM 1.0 MAX_R_DEG 0.1
                ARGS --illum-ref 6500K --illum 6500K,exposure=0.5 --photometric normalised)
  msvs_sim_test(illum_shadow_plain 1 ARGS --illum-ref 6500K --illum 6500K,shadow=0.3)
  msvs_sim_test(illum_shadow_local 0 MAX_T_MM 3.0 MAX_R_DEG 0.2
                ARGS --illum-ref 6500K --illum 6500K,shadow=0.3 --photometric local)
  # At low light under the photon-counting sensor the SNR-weighted mean ends within 0.5 mm (0.28;
  # the band mean, its equal-weight self, 0.74 mm).
  msvs_sim_test(sensor_snr 0 MAX_T_MM 0.5 MAX_R_DEG 0.05 ARGS --sensor toucan,electrons=100 --fusion snr)
endif()
msvs_cli_test(sim_illum_bad 2 "--illum: illumination 'exposur=2': unknown key 'exposur'" sim --illum exposur=2)
msvs_cli_test(sim_sensor_bad 2 "--sensor: sensor 'toucan,gain=2': unknown key 'gain'" sim --sensor toucan,gain=2)
msvs_cli_test(scene_illum 0 "wrote .*lit.tif: scene field seed 2, 10 bands, 64x64" scene --name field --seed 2 --size 64 --illum 4000K,shadow=0.3 --out ${_tmp}/lit.tif)
msvs_cli_test(scene_illum_bad 2 "--illum: illumination .5K.: " scene --illum 5K --out ${_tmp}/never.tif)
msvs_cli_test(sim_plot_needs_lab 2 "msvs-lab" sim --plot x.png)
msvs_cli_test(sim_bad_init 2 "--init: expected six numbers" sim --init "1 2 3")

# Fusion from the command line, and damaged weights files.
msvs_cli_test(scene_small 0 "wrote .*small.tif: scene forest seed 5, 10 bands, 96x96" scene --name forest --seed 5 --size 96 --out ${_tmp}/small.tif)
foreach(m ps mean pca lb)
  # The fused image's statistics: a mean inside (0, 1) (the fusions' output range on a scene).
  msvs_cli_test(fuse_${m} 0 "fused .* with ${m} in [0-9.]+ ms -> .*fused_${m}.png \\(min -?[0-9.]+, mean 0\\.[0-9]*[1-9][0-9]*, max [0-9.]+\\)" fuse --in ${_tmp}/small.tif --method ${m} --out ${_tmp}/fused_${m}.png)
  set_tests_properties(cli_fuse_${m} PROPERTIES DEPENDS cli_scene_small)
endforeach()
# The illumination-augmented encoder is committed calibrated: the fixed-point engine takes it.
msvs_cli_test(fuse_lb_illum_fixed 0 "fused .* with lb in [0-9.]+ ms" fuse --in ${_tmp}/small.tif --method lb --engine fixed --weights ${CMAKE_SOURCE_DIR}/fusion/models/encoder_image_illum.msvsw --out ${_tmp}/fused_illum.png)
set_tests_properties(cli_fuse_lb_illum_fixed PROPERTIES DEPENDS cli_scene_small)
set(_w ${CMAKE_SOURCE_DIR}/fusion/models/encoder_image.msvsw)
add_test(NAME cli_fuse_corrupt_weights
         COMMAND ${CMAKE_COMMAND} -DEMU=${_emu} -DWEIGHTS=${_w} -DWORKDIR=${_tmp} -DCUBE=${_tmp}/small.tif
                 -DMSVS=$<TARGET_FILE:msvs> -P ${CMAKE_CURRENT_SOURCE_DIR}/corrupt_weights.cmake)
set_tests_properties(cli_fuse_corrupt_weights PROPERTIES LABELS cli DEPENDS cli_scene_small)
msvs_cli_test(fuse_missing_weights 2 "cannot open weights file" fuse --in ${_tmp}/small.tif --method lb --weights ${_tmp}/none.msvsw --out ${_tmp}/x.png)
set_tests_properties(cli_fuse_missing_weights PROPERTIES DEPENDS cli_scene_small)
# The learned fusion servoing (small image to keep the float engine's time down).
msvs_sim_test(lb_clean 0 MAX_T_MM 2.0 MAX_R_DEG 0.2 ARGS --fusion lb --size 256x256 --max-iters 150)
# The simulated TOUCAN transport: every frame goes raw 12-bit mosaic -> frame health -> demosaic.
# The transport's own accuracy with the photometric law alone from the start; with the phases the run
# converges too but ends about 1.5 mm off (Pixel Selection's per-pixel band choice flickers with the
# sub-pixel motion of the demosaicked mosaic near the goal, and the law then circles 1-2 mm away).
msvs_sim_test(toucan_camera 0 MAX_ITERS 60 MAX_T_MM 1.0 MAX_R_DEG 0.1 ARGS --camera toucan --fusion ps --size 256x256 --phases dvs)
msvs_sim_test(toucan_camera_phases 0 MAX_ITERS 80 MAX_T_MM 3.0 MAX_R_DEG 0.2 ARGS --camera toucan --fusion ps --size 256x256)
# Large displacements (registration, tracking, then DVS): ViSP's scenario from 0.4 m and 150 degrees
# and the issue's other starts, each to 0.5 mm / 0.05 degrees.
set(_far_starts "0 0 -0.4 0 0 -150" "0 0 -0.3 0 0 -40" "0 0 -0.4 0 0 90" "0 0 0.4 0 0 150" "0.1732 0.1456 -0.1281 10 -6 -20")
set(_i 0)
foreach(start IN LISTS _far_starts)
  msvs_sim_test(visp_far_${_i} 0 MAX_ITERS 120 MAX_T_MM 0.5 MAX_R_DEG 0.05 ARGS --scenario visp --init "${start}")
  math(EXPR _i "${_i} + 1")
endforeach()
# The same start with the photometric law alone loses the plane (the reason for the phases).
msvs_sim_test(visp_far_dvs_only 1 ARGS --scenario visp --init "0.1732 0.1456 -0.1281 10 -6 -20" --phases dvs)

# The replay transport feeding msvs sim (open loop): the first recorded cube is the reference view.
msvs_cli_test(sim_replay 0 "REPLAYED: .* 64x64: stopped after 2 iterations \\(replay ended\\).*camera replay .*frames 3, good 3"
              sim --camera replay --replay ${_tmp}/scene.tif ${_tmp}/scene.tif ${_tmp}/scene.tif --size 64x64 --fusion ps --replay-rate 50)
set_tests_properties(cli_sim_replay PROPERTIES DEPENDS cli_scene_write)
msvs_cli_test(sim_replay_size 2 "replay frames are 64x64, the camera is 96x96" sim --camera replay --replay ${_tmp}/scene.tif --size 96x96)
set_tests_properties(cli_sim_replay_size PROPERTIES DEPENDS cli_scene_write)

# The robot service (issue: firmware). Config checks, a short run on simulated hardware, the unit.
msvs_cli_test(run_check_default_config 0 "interface = \"can0\"" run --config ${CMAKE_SOURCE_DIR}/firmware/config/msvs.toml --check-config)
msvs_cli_test(run_config_typo 2 "run_typo.toml:3: unknown key 'servo.gian_v' \\(did you mean 'servo.gain_v'\\?\\)" run --config ${CMAKE_CURRENT_SOURCE_DIR}/run_typo.toml)
msvs_cli_test(run_config_missing 2 "cannot open '.*nope.toml'" run --config ${_tmp}/nope.toml)
msvs_cli_test(run_sim_quick 0 "msvs run: CONVERGED after" run --config ${CMAKE_CURRENT_SOURCE_DIR}/run_quick.toml --json ${_tmp}/run_quick.json)
msvs_cli_test(run_v4l2_needs_calibration 2 "camera.transport = \"v4l2\" needs camera.calibration" run --config ${CMAKE_CURRENT_SOURCE_DIR}/run_v4l2_nocal.toml --check-config)
if(TARGET msvs-lab)
  # The vendor's per-unit XML to our calibration format, then read back by the firmware's parser.
  add_test(NAME cli_toucan_import
           COMMAND ${CMAKE_COMMAND} -DRC=0 "-DREGEX=toucan-import: Toucan-FIXTURE .*10 bands 430..870 nm, crosstalk 10x10"
                   -DWORKDIR=${_tmp} "-DARGS=$<TARGET_FILE:msvs-lab>;toucan-import;--xml;${CMAKE_CURRENT_SOURCE_DIR}/silios_unit.xml;--out;${_tmp}/imported_unit.toml"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/run_expect.cmake)
  add_test(NAME cli_toucan_import_bad
           COMMAND ${CMAKE_COMMAND} -DRC=2 "-DREGEX=run_typo.toml: not well-formed XML"
                   -DWORKDIR=${_tmp} "-DARGS=$<TARGET_FILE:msvs-lab>;toucan-import;--xml;${CMAKE_CURRENT_SOURCE_DIR}/run_typo.toml;--out;${_tmp}/x.toml"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/run_expect.cmake)
  set_tests_properties(cli_toucan_import cli_toucan_import_bad PROPERTIES LABELS cli)
endif()
find_program(SYSTEMD_ANALYZE systemd-analyze)
if(SYSTEMD_ANALYZE AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME service_unit_verify
           COMMAND ${SYSTEMD_ANALYZE} verify ${CMAKE_BINARY_DIR}/firmware/test-unit/msvs.service)
  set_tests_properties(service_unit_verify PROPERTIES LABELS cli)
endif()

# An x86-64 CPU without AVX-512 or AVX-VNNI (qemu's Haswell model: AVX2): the fixed encoder picks its
# AVX2 kernels there and stays bit-exact, and the whole firmware binary runs, so the run-time
# dispatch never reaches another instruction set's code.
find_program(QEMU_X86 qemu-x86_64-static)
if(QEMU_X86 AND NOT CMAKE_CROSSCOMPILING AND MSVS_SANITIZE STREQUAL "" AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_test(NAME fixed_encoder_on_avx2_cpu
           COMMAND ${CMAKE_COMMAND} "-DEMU=${QEMU_X86};-cpu;Haswell" -DRC=0
                   "-DREGEX=\\[  PASSED  \\] 2 tests"
                   -DWORKDIR=${_tmp} "-DARGS=$<TARGET_FILE:test_fixed_encoder>;--gtest_filter=FixedEncoder.*BitExact*"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/run_expect.cmake)
  add_test(NAME cli_bench_encoder_on_avx2_cpu
           COMMAND ${CMAKE_COMMAND} "-DEMU=${QEMU_X86};-cpu;Haswell" -DRC=0
                   "-DREGEX=float engine[^\n]*\n  fixed-point, avx2 [^\n]*PSNR vs float [4-9][0-9]"
                   -DWORKDIR=${_tmp} "-DARGS=$<TARGET_FILE:msvs>;bench;encoder;--size;32"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/run_expect.cmake)
  set_tests_properties(fixed_encoder_on_avx2_cpu cli_bench_encoder_on_avx2_cpu PROPERTIES LABELS cli)
endif()

# The reference kept across restarts, end to end (capture, restart elsewhere, servo; a damaged file refused).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME cli_run_restart COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_restart.sh $<TARGET_FILE:msvs> ${_tmp}/restart)
  set_tests_properties(cli_run_restart PROPERTIES LABELS cli TIMEOUT 300)
endif()
# The desk robot run under another light than the reference's (docs/illumination.md).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME cli_run_relit COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_relit.sh $<TARGET_FILE:msvs> ${_tmp}/relit
                                      ${CMAKE_SOURCE_DIR})
  set_tests_properties(cli_run_relit PROPERTIES LABELS cli TIMEOUT 400)
  # The light twice as bright: a fixed exposure saturates most of the view; the auto-exposure, which
  # holds the reference's level, halves it (10 ms -> 5 ms).
  add_test(NAME cli_run_relit_auto_exposure
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_relit.sh $<TARGET_FILE:msvs> ${_tmp}/relit-ae ${CMAKE_SOURCE_DIR}
                   cct=6500,exposure=2 5.0)
  set_tests_properties(cli_run_relit_auto_exposure PROPERTIES LABELS cli TIMEOUT 400)
endif()
# The committed configuration reference is the schema's (scripts/gen-config-doc.sh regenerates it).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME config_reference_current
           COMMAND bash -c "bash ${CMAKE_SOURCE_DIR}/scripts/gen-config-doc.sh $<TARGET_FILE:msvs> ${_tmp}/config-reference.md && diff -u ${CMAKE_SOURCE_DIR}/docs/config-reference.md ${_tmp}/config-reference.md || { echo 'docs/config-reference.md is stale: run bash scripts/gen-config-doc.sh'; exit 1; }")
  set_tests_properties(config_reference_current PROPERTIES LABELS cli)
endif()
