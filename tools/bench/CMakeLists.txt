# msvs-bench: DVS (vs ViSP), registration, encoder (vs LibTorch) side by side on one machine.
add_executable(msvs-bench bench_main.cpp registration_bench.cpp dvs_bench.cpp)
target_link_libraries(msvs-bench PRIVATE msvs_app msvs_drivers msvs_control msvs_fusion msvs_cli11 msvs_warnings)
if(TARGET msvs_torch)
  target_link_libraries(msvs-bench PRIVATE msvs_torch)
endif()
if(TARGET msvs_visp_shim)
  target_link_libraries(msvs-bench PRIVATE msvs_visp_shim)
endif()

# Kernel benchmarks (Google Benchmark from Debian).
if(benchmark_FOUND)
  add_executable(bench_encoder_kernels encoder_kernels.cpp)
  target_link_libraries(bench_encoder_kernels PRIVATE msvs_fusion msvs_models msvs_drivers benchmark::benchmark msvs_warnings)
  # The peak loops use AVX-512 intrinsics under target attributes (GCC 12 header false positive).
  target_compile_options(bench_encoder_kernels PRIVATE -Wno-uninitialized $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  # Issue-slot and line-crossing-load probes (inline assembly; prints, asserts nothing).
  add_executable(pipe_probe pipe_probe.cpp)
  target_link_libraries(pipe_probe PRIVATE msvs_warnings)
endif()
