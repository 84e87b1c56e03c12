// Fixed-point planar kernels, AVX2 build (see fixed_kernels_avx2.inc).
#include "fixed_kernels.hpp"

#if defined(__x86_64__) && defined(__AVX2__)
#include "fixed_kernels_avx2.inc"
namespace msvs::fixedk {
RowFn row_fn_avx2(int wd) { return wd == 16 ? &planar_rows<avx2::Kernels> : nullptr; }
BandFn band_fn_avx2(int wd) { return wd == 16 ? &planar_band<avx2::Kernels> : nullptr; }
}  // namespace msvs::fixedk
#else
namespace msvs::fixedk {
RowFn row_fn_avx2(int) { return nullptr; }
BandFn band_fn_avx2(int) { return nullptr; }
}  // namespace msvs::fixedk
#endif
