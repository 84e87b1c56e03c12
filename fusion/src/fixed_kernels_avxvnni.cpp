// Fixed-point planar kernels, AVX2 + AVX-VNNI build (see fixed_kernels_avx2.inc): compiled with
// -mavxvnni, called only when the CPU has it. Empty elsewhere.
#include "fixed_kernels.hpp"

#if defined(__x86_64__) && defined(MSVS_HAVE_AVXVNNI_TU)
#define MSVS_AVX2_VNNI 1
#include "fixed_kernels_avx2.inc"
namespace msvs::fixedk {
RowFn row_fn_avxvnni(int wd) { return wd == 16 ? &planar_rows<avxvnni::Kernels> : nullptr; }
BandFn band_fn_avxvnni(int wd) { return wd == 16 ? &planar_band<avxvnni::Kernels> : nullptr; }
}  // namespace msvs::fixedk
#else
namespace msvs::fixedk {
RowFn row_fn_avxvnni(int) { return nullptr; }
BandFn band_fn_avxvnni(int) { return nullptr; }
}  // namespace msvs::fixedk
#endif
