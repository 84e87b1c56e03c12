// Fixed-point row kernels, avx512 build (see fixed_kernels.hpp).
#define MSVS_FIXEDK_NS avx512
// AVX-512 (F, BW, VL, DQ, VNNI), chosen at run time when the CPU has it. Empty elsewhere.
#if defined(__x86_64__) && defined(MSVS_HAVE_AVX512_TU)
#define MSVS_FIXEDK_VNNI 1
#include "fixed_kernels.inc"
namespace msvs::fixedk {
RowFn row_fn_avx512(int wd) { return avx512::row_fn(wd); }
}  // namespace msvs::fixedk
#else
#include "fixed_kernels.hpp"
namespace msvs::fixedk {
RowFn row_fn_avx512(int) { return nullptr; }
}  // namespace msvs::fixedk
#endif
