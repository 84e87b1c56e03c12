# Implementations of hal interfaces, by kind (the public headers stay in include/msvs/drivers):
#   src/io      file formats: TIFF, ENVI, PNG, PNM, sample quantisation, SILIOS' unit XML
#   src/linux   Linux back ends: SocketCAN, the shared-memory camera ring, V4L2, the thread pool, the
#               ROS 2 bridge link's protocol
#   src/agilex  the AgileX CAN protocol V2 codec and the SCOUT MINI base driver
#   src/toucan  the TOUCAN camera pipeline: mosaic, calibration, frame health, auto-exposure, camera
#               sources
#   src/telemetry  the MCAP writer and recorder, the Foxglove WebSocket server
#   src/sim     simulated hardware: scenes, the virtual camera, the wall world, the emulated base
#               and its in-process CAN bus
add_library(msvs_drivers STATIC
  src/io/quantise.cpp
  src/io/tiff_io.cpp
  src/io/envi_io.cpp
  src/io/image_io.cpp
  src/io/pnm_io.cpp
  src/linux/thread_pool.cpp
  src/linux/socketcan.cpp
  src/linux/v4l2_camera.cpp
  src/linux/shm_ring.cpp
  src/linux/bridge_link.cpp
  src/agilex/agilex_v2.cpp
  src/agilex/agilex_base.cpp
  src/toucan/toucan.cpp
  src/toucan/camera_sources.cpp
  src/toucan/auto_exposure.cpp
  src/sim/illumination.cpp
  src/sim/sensor_model.cpp
  src/sim/scene.cpp
  src/sim/sim_camera.cpp
  src/sim/sim_outcome.cpp
  src/sim/perturbation.cpp
  src/sim/scout_emulator.cpp
  src/sim/wall_world.cpp
  src/sim/sim_can_bus.cpp
  src/telemetry/mcap.cpp
  src/telemetry/mcap_recorder.cpp
  src/telemetry/foxglove_ws.cpp)
target_include_directories(msvs_drivers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_drivers PUBLIC msvs_hal Threads::Threads PRIVATE msvs_warnings msvs_tiff msvs_png msvs_toml msvs_eigen msvs_zstd)

# The vendor characteristics import (host tools only: libxml2 is a shared library).
if(NOT CMAKE_CROSSCOMPILING)
  find_package(LibXml2 REQUIRED)
  add_library(msvs_vendor STATIC src/io/silios_xml.cpp)
  target_link_libraries(msvs_vendor PUBLIC msvs_drivers PRIVATE LibXml2::LibXml2 msvs_warnings)
endif()
