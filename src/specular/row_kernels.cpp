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
#ifdef SF_HAVE_AVX512_KERNELS
namespace avx512 {
extern const RowKernels kKernels;
}
#endif

namespace {
const RowKernels &pick() {
  /* SF_SPECULAR_KERNELS=baseline or =avx2 caps the choice (for comparisons and for testing
   * every copy on one machine). */
  const char *force = std::getenv("SF_SPECULAR_KERNELS");
  const bool only_baseline = force && std::strcmp(force, "baseline") == 0;
  const bool at_most_avx2 = only_baseline || (force && std::strcmp(force, "avx2") == 0);
  (void)at_most_avx2;
#ifdef SF_HAVE_AVX512_KERNELS
  if (!at_most_avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl") &&
      __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx2") &&
      __builtin_cpu_supports("fma"))
    return avx512::kKernels;
#endif
#ifdef SF_HAVE_AVX2_KERNELS
  if (!only_baseline && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
    return avx2::kKernels;
#endif
  return baseline::kKernels;
}
} // namespace

const RowKernels &rowKernels() {
  static const RowKernels &k = pick();
  return k;
}

const char *rowKernelsName() {
  const RowKernels *k = &rowKernels();
#ifdef SF_HAVE_AVX512_KERNELS
  if (k == &avx512::kKernels)
    return "avx512";
#endif
#ifdef SF_HAVE_AVX2_KERNELS
  if (k == &avx2::kKernels)
    return "avx2";
#endif
  return "baseline";
}

} // namespace specular
} // namespace sf
