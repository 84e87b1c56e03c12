# Pure control: DVS, adaptive gain, safety. No I/O, no clocks; links hal only (never drivers).
add_library(msvs_control STATIC src/dvs.cpp src/photometric.cpp src/base_servo.cpp src/safety.cpp src/planar_tracker.cpp src/docking.cpp src/registration.cpp src/keypoints.cpp src/servo_phases.cpp src/convergence.cpp src/dock_estimate.cpp)
target_include_directories(msvs_control PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_control PUBLIC msvs_hal PRIVATE msvs_warnings)
