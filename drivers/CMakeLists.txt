# Implementations of hal interfaces, file formats, protocol codecs and simulated hardware.
add_library(msvs_drivers STATIC
  src/quantise.cpp
  src/tiff_io.cpp
  src/envi_io.cpp
  src/image_io.cpp
  src/scene.cpp
  src/sim_camera.cpp
  src/pnm_io.cpp
  src/weights_file.cpp
  src/thread_pool.cpp
  src/agilex_v2.cpp
  src/agilex_base.cpp
  src/scout_emulator.cpp
  src/socketcan.cpp
  src/toucan.cpp
  src/camera_sources.cpp)
target_include_directories(msvs_drivers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_drivers PUBLIC msvs_hal msvs_fusion Threads::Threads PRIVATE msvs_warnings msvs_tiff msvs_png msvs_toml msvs_eigen)
