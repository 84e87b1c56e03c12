// Fixed-point row kernels, base build (see fixed_kernels.hpp).
#define MSVS_FIXEDK_NS base
// The build's baseline ISA (AVX2+FMA on x86-64, NEON on aarch64), vectorised by the compiler.
#include "fixed_kernels.inc"
namespace msvs::fixedk {
RowFn row_fn_base(int wd) { return base::row_fn(wd); }
}  // namespace msvs::fixedk
