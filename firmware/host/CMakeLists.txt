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

if(OpenCV_FOUND)
  add_executable(msvs-lab lab_main.cpp plot.cpp fusion_eval.cpp)
  target_include_directories(msvs-lab SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(msvs-lab PRIVATE msvs_app msvs_warnings ${OpenCV_LIBS})
endif()
