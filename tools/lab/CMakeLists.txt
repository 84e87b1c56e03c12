# msvs-lab: the evaluation report, figures, basin sweeps, fusion and quantisation studies (OpenCV).
if(OpenCV_FOUND)
  add_executable(msvs-lab lab_main.cpp plot.cpp fusion_eval.cpp quant_tools.cpp eval.cpp eval_report.cpp basin.cpp
                          lookat_starts.cpp bench_lookat.cpp bench_lookat_report.cpp)
  target_include_directories(msvs-lab SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(msvs-lab PRIVATE msvs_app msvs_vendor msvs_warnings ${OpenCV_LIBS})
  if(TARGET msvs_visp_shim)
    # The eval report puts ViSP's own servo beside msvs on ViSP's example.
    target_link_libraries(msvs-lab PRIVATE msvs_visp_shim)
  endif()
  # The reduced evaluation in the default tests (release only: label eval, see CMakePresets.json),
  # checked by value: eval_check.cmake.
  add_test(NAME eval_quick COMMAND ${CMAKE_COMMAND} -DLAB=$<TARGET_FILE:msvs-lab> -DOUT=${CMAKE_BINARY_DIR}/eval-quick
                                   -P ${CMAKE_CURRENT_SOURCE_DIR}/eval_check.cmake)
  set_tests_properties(eval_quick PROPERTIES LABELS eval TIMEOUT 1200 PASS_REGULAR_EXPRESSION
                                             "ok: 16/16 clean runs converged, [0-9]+/8 of lb's noisy runs at the noise floor, [0-9]+ figures, report regenerated")
  # The committed evaluation (docs/eval-256) regenerated from its results.json byte for byte.
  add_test(NAME eval_256_report_current
           COMMAND ${CMAKE_COMMAND} -DLAB=$<TARGET_FILE:msvs-lab> -DDIR=${PROJECT_SOURCE_DIR}/docs/eval-256
                   -DTMP=${CMAKE_BINARY_DIR}/eval-256-report -P ${CMAKE_CURRENT_SOURCE_DIR}/report_current.cmake)
  set_tests_properties(eval_256_report_current PROPERTIES LABELS structure)
  # The README's results block is what docs/eval-256/results.json gives (scripts/results_summary.py).
  find_package(Python3 COMPONENTS Interpreter)
  add_test(NAME readme_results_current
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/results_summary.py
                   ${PROJECT_SOURCE_DIR}/docs/eval-256/results.json --check ${PROJECT_SOURCE_DIR}/README.md)
  set_tests_properties(readme_results_current PROPERTIES LABELS structure)
  # The look-at benchmark's committed start sets are the generator's.
  add_test(NAME lookat_starts_current
           COMMAND ${CMAKE_COMMAND} -DLAB=$<TARGET_FILE:msvs-lab> -DDIR=${PROJECT_SOURCE_DIR}/docs/bench-lookat
                   -DTMP=${CMAKE_BINARY_DIR}/lookat-starts -P ${CMAKE_CURRENT_SOURCE_DIR}/starts_current.cmake)
  set_tests_properties(lookat_starts_current PROPERTIES LABELS structure)
endif()
