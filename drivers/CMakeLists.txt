# Implementations of hal interfaces, file formats, protocol codecs and simulated hardware.
add_library(msvs_drivers STATIC
  src/quantise.cpp
  src/tiff_io.cpp
  src/envi_io.cpp
  src/image_io.cpp
  src/scene.cpp
  src/sim_camera.cpp
  src/pnm_io.cpp
  src/thread_pool.cpp
  src/agilex_v2.cpp
  src/agilex_base.cpp
  src/scout_emulator.cpp
  src/socketcan.cpp
  src/toucan.cpp
  src/camera_sources.cpp
  src/v4l2_camera.cpp
  src/shm_ring.cpp
  src/wall_world.cpp
  src/sim_can_bus.cpp)
target_include_directories(msvs_drivers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_drivers PUBLIC msvs_hal Threads::Threads PRIVATE msvs_warnings msvs_tiff msvs_png msvs_toml msvs_eigen)

# The vendor characteristics import (host tools only: libxml2 is a shared library).
if(NOT CMAKE_CROSSCOMPILING)
  find_package(LibXml2 REQUIRED)
  add_library(msvs_vendor STATIC src/silios_xml.cpp)
  target_link_libraries(msvs_vendor PUBLIC msvs_drivers PRIVATE LibXml2::LibXml2 msvs_warnings)
endif()
