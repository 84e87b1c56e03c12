# firmware/: the config schema, the console verbs, thread classes, the reference store, health.
foreach(t test_run_config test_console test_thread_class test_reference_store test_health)
  msvs_unit_test(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE msvs_app)
endforeach()
