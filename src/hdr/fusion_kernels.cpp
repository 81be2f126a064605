#define SF_FUSION_NS baseline
#include "hdr/fusion_kernels_impl.h"

#include <cstdlib>
#include <cstring>

namespace sf {
namespace hdr {

#ifdef SF_HAVE_HDR_AVX2_KERNELS
namespace avx2 {
extern const FusionKernels kKernels;
}
#endif

namespace {
bool cpuHasAvx2() {
#ifdef SF_HAVE_HDR_AVX2_KERNELS
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
  return false;
#endif
}
} // namespace

const FusionKernels &fusionKernelsBaseline() {
  return baseline::kKernels;
}

const FusionKernels *fusionKernelsAvx2() {
#ifdef SF_HAVE_HDR_AVX2_KERNELS
  return cpuHasAvx2() ? &avx2::kKernels : nullptr;
#else
  return nullptr;
#endif
}

const FusionKernels &fusionKernels() {
  static const FusionKernels &k = []() -> const FusionKernels & {
    const char *force = std::getenv("SF_HDR_KERNELS");
    const FusionKernels *a = fusionKernelsAvx2();
    if (a && !(force && std::strcmp(force, "baseline") == 0))
      return *a;
    return baseline::kKernels;
  }();
  return k;
}

const char *fusionKernelsName() {
  return &fusionKernels() == &baseline::kKernels ? "baseline" : "avx2";
}

} // namespace hdr
} // namespace sf
