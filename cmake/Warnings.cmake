# Project-wide warning and sanitizer flags, applied through one interface target so third-party
# code (GoogleTest, Eigen as SYSTEM) is not affected.
add_library(msvs_warnings INTERFACE)
target_compile_options(msvs_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion -Wdouble-promotion
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wformat=2
  $<$<BOOL:${MSVS_WERROR}>:-Werror>)

if(MSVS_SANITIZE)
  add_compile_options(-fsanitize=${MSVS_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${MSVS_SANITIZE})
endif()

# msvs_static_executable(target): link fully static (the firmware, every cross-built test).
function(msvs_static_executable target)
  if(MSVS_SANITIZE)
    return()  # sanitizer runtimes do not link statically
  endif()
  target_link_options(${target} PRIVATE -static)
  # glibc's static libpthread needs the whole archive for std::thread in a static binary.
  target_link_libraries(${target} PRIVATE -Wl,--whole-archive -lpthread -Wl,--no-whole-archive)
endfunction()

# Instruction-set baseline. x86-64: AVX2 + FMA (x86-64-v3, every x86 robot PC since 2013); wider
# kernels are chosen at run time where they exist. aarch64: NEON is part of the base ISA.
set(MSVS_X86_LEVEL "x86-64-v3" CACHE STRING "x86-64 -march baseline")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_compile_options(-march=${MSVS_X86_LEVEL})
endif()
