# control/: the base law, safety, convergence and the docking estimate.
foreach(t test_safety test_base_servo test_convergence test_noise_floor test_keypoints)
  msvs_unit_test(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE msvs_control)
endforeach()
