# Pure fusion and inference. No I/O, no clocks; links hal only (never drivers).
add_library(msvs_fusion STATIC src/gradient.cpp src/fusion.cpp src/weights.cpp src/encoder.cpp)
target_include_directories(msvs_fusion PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_fusion PUBLIC msvs_hal PRIVATE msvs_warnings)

if(MSVS_HOST_TOOLS AND NOT CMAKE_CROSSCOMPILING)
  add_subdirectory(train)
endif()
add_subdirectory(models)
