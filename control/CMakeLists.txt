# Pure control: DVS, adaptive gain, safety. No I/O, no clocks; links hal only (never drivers).
add_library(msvs_control INTERFACE)
target_include_directories(msvs_control INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_control INTERFACE msvs_hal)
