#define SF_ROW_NS baseline
#include "specular/row_kernels_impl.h"

#include <cstdlib>
#include <cstring>

namespace sf {
namespace specular {

#ifdef SF_HAVE_AVX2_KERNELS
namespace avx2 {
extern const RowKernels kKernels;
}
#endif

namespace {
bool useAvx2() {
#ifdef SF_HAVE_AVX2_KERNELS
  /* SF_SPECULAR_KERNELS=baseline forces the portable build (for comparisons). */
  const char *force = std::getenv("SF_SPECULAR_KERNELS");
  if (force && std::strcmp(force, "baseline") == 0)
    return false;
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
  return false;
#endif
}
} // namespace

const RowKernels &rowKernels() {
#ifdef SF_HAVE_AVX2_KERNELS
  static const RowKernels &k = useAvx2() ? avx2::kKernels : baseline::kKernels;
#else
  static const RowKernels &k = baseline::kKernels;
#endif
  return k;
}

const char *rowKernelsName() {
  return &rowKernels() == &baseline::kKernels ? "baseline" : "avx2";
}

} // namespace specular
} // namespace sf
