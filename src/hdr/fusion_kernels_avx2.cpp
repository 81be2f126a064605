/* The AVX2 build of the fusion row kernels (compiled with -mavx2 -mfma, see meson.build). */
#define CV_CPU_DISPATCH_MODE AVX2
#define SF_FUSION_NS avx2
#define SF_FUSION_AVX2 1
#include "hdr/fusion_kernels_impl.h"
