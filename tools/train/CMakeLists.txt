# msvs-train: host-only, built when LibTorch (Debian's libtorch-dev) is found.
if(TARGET msvs_torch)
  add_executable(msvs-train train_main.cpp)
  target_link_libraries(msvs-train PRIVATE msvs_torch msvs_drivers msvs_fusion msvs_cli11)
endif()
