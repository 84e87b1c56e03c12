# Pure fusion and inference. No I/O, no clocks; links hal only (never drivers).
add_library(msvs_fusion STATIC src/gradient.cpp src/fusion.cpp src/weights.cpp src/encoder.cpp
            src/fixed_encoder.cpp src/fixed_kernels_scalar.cpp src/fixed_kernels_base.cpp src/fixed_kernels_avx512.cpp
            src/fixed_kernels_avx2.cpp src/fixed_kernels_avxvnni.cpp src/fixed_kernels_neon.cpp
            src/float_kernels_avx512.cpp)
# One requantisation rule everywhere: no FMA contraction in the integer kernels (bit-exact builds).
set_source_files_properties(src/fixed_kernels_scalar.cpp src/fixed_kernels_base.cpp src/fixed_kernels_avx512.cpp
                            src/fixed_kernels_avx2.cpp src/fixed_kernels_avxvnni.cpp src/fixed_kernels_neon.cpp
                            src/fixed_encoder.cpp PROPERTIES COMPILE_OPTIONS
                            "-ffp-contract=off;-Wno-sign-conversion;-Wno-double-promotion")
# (Index arithmetic over fixed channel counts and float->double constant folding: the two warnings
# above only add casts there; -Wconversion stays on.)
set_property(SOURCE src/fixed_kernels_scalar.cpp APPEND PROPERTY COMPILE_OPTIONS -fno-tree-vectorize)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_property(SOURCE src/fixed_kernels_avx512.cpp APPEND PROPERTY COMPILE_OPTIONS
               -mavx512f -mavx512bw -mavx512vl -mavx512dq -mavx512vnni -mavx512vbmi -mavx512vbmi2 -mprefer-vector-width=512)
  set_property(SOURCE src/fixed_kernels_avx512.cpp APPEND PROPERTY COMPILE_DEFINITIONS MSVS_HAVE_AVX512_TU)
  set_property(SOURCE src/fixed_kernels_avxvnni.cpp APPEND PROPERTY COMPILE_OPTIONS -mavxvnni)
  set_property(SOURCE src/fixed_kernels_avxvnni.cpp APPEND PROPERTY COMPILE_DEFINITIONS MSVS_HAVE_AVXVNNI_TU)
  set_source_files_properties(src/float_kernels_avx512.cpp PROPERTIES COMPILE_DEFINITIONS MSVS_HAVE_AVX512_TU
                              COMPILE_OPTIONS "-mavx512f;-mavx512dq;-mavx512bw;-mavx512vl;-Wno-uninitialized;$<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>;-Wno-sign-conversion")
  # GCC 12's AVX-512 intrinsic headers trip its own (maybe-)uninitialized warning through
  # _mm512_undefined_* (a known false positive); it is silenced for this file only.
  set_property(SOURCE src/fixed_kernels_avx512.cpp APPEND PROPERTY COMPILE_OPTIONS -Wno-uninitialized $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
endif()
if(CMAKE_SYSTEM_PROCESSOR MATCHES "aarch64|arm64")
  # The dot-product extension (ARMv8.2 FEAT_DotProd) for this file only; used when the CPU reports it.
  set_property(SOURCE src/fixed_kernels_neon.cpp APPEND PROPERTY COMPILE_OPTIONS -march=armv8.2-a+dotprod)
endif()
target_include_directories(msvs_fusion PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_fusion PUBLIC msvs_hal PRIVATE msvs_warnings)

add_subdirectory(models)
