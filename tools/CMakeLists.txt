# Every host program: desk tools (dynamic; may link OpenCV, LibTorch, ViSP), the emulated base and
# the camera bridge. None is part of the firmware; each links the project's libraries as targets.
#   lab/           msvs-lab: evaluation, figures, basin sweeps, fusion and quantisation studies (OpenCV)
#   bench/         msvs-bench (DVS, registration, encoder vs LibTorch / ViSP) and the kernel benches
#   visp/          msvs_visp_shim: ViSP's photometric servo behind a C++20-clean interface
#   torch/         msvs_torch: the LibTorch autoencoder (trainer, equality test, bench)
#   train/         msvs-train: trains the autoencoders (LibTorch)
#   scout_emu/     msvs-scout-emu: the emulated SCOUT MINI on a CAN interface (static; HIL VM)
#   aravis_bridge/ msvs-aravis-bridge: a GenICam camera into the firmware's shared-memory ring
#   ros2_bridge/   msvs-ros2-bridge: the scout_ros2 contract on ROS 2's DDS wire (Cyclone DDS)
add_subdirectory(scout_emu)
if(NOT CMAKE_CROSSCOMPILING AND MSVS_SANITIZE STREQUAL "")
  add_subdirectory(aravis_bridge)
endif()
if(MSVS_ROS2_BRIDGE AND MSVS_SANITIZE STREQUAL "")
  add_subdirectory(ros2_bridge)  # host and aarch64 (Debian's multiarch Cyclone DDS)
endif()
if(MSVS_HOST_TOOLS AND NOT CMAKE_CROSSCOMPILING)
  # Here, not in torch/: LibTorch's imported targets are visible to the folder that found them and
  # its sub-folders only, and bench/ and train/ link them through msvs_torch.
  find_package(Torch QUIET PATHS /usr/lib/x86_64-linux-gnu/cmake/Torch)
  add_subdirectory(visp)
  add_subdirectory(torch)
  add_subdirectory(train)
  add_subdirectory(bench)
  add_subdirectory(lab)
endif()
