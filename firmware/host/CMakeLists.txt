# Host-only desk tools (dynamic; may link OpenCV, LibTorch, ViSP). Never part of the firmware.
add_executable(msvs-bench bench_main.cpp ${CMAKE_SOURCE_DIR}/control/bench/dvs_bench.cpp)
target_include_directories(msvs-bench PRIVATE ${CMAKE_SOURCE_DIR}/control/bench)
target_link_libraries(msvs-bench PRIVATE msvs_drivers msvs_control msvs_fusion msvs_cli11 msvs_warnings)
if(VISP_FOUND)
  # ViSP 3.5 headers are C++17-only and not warning-clean: one C++17 file, system includes.
  add_library(msvs_visp_shim OBJECT ${CMAKE_SOURCE_DIR}/control/bench/visp_shim.cpp)
  set_target_properties(msvs_visp_shim PROPERTIES CXX_STANDARD 17)
  target_include_directories(msvs_visp_shim SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})
  target_compile_options(msvs_visp_shim PRIVATE ${VISP_CFLAGS_OTHER})
  target_compile_definitions(msvs-bench PRIVATE MSVS_HAVE_VISP)
  target_link_libraries(msvs-bench PRIVATE msvs_visp_shim ${VISP_LINK_LIBRARIES})
endif()
