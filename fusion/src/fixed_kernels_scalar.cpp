// Fixed-point row kernels, scalar build (see fixed_kernels.hpp).
#define MSVS_FIXEDK_NS scalar
// The reference: compiled without auto-vectorisation (CMake sets -fno-tree-vectorize for this file).
#include "fixed_kernels.inc"
namespace msvs::fixedk {
RowFn row_fn_scalar(int wd) { return scalar::row_fn(wd); }
}  // namespace msvs::fixedk
