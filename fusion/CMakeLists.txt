# Pure fusion and inference. No I/O, no clocks; links hal only (never drivers).
add_library(msvs_fusion INTERFACE)
target_include_directories(msvs_fusion INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_fusion INTERFACE msvs_hal)
