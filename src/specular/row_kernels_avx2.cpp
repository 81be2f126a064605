/* The AVX2 build of the row kernels (compiled with -mavx2 -mfma -mf16c, see meson.build).
 * Outside OpenCV's own build its headers only enable SSE2, whatever the compiler flags; the
 * universal intrinsics take their width from these CV_* switches, so they are set here (without
 * them this copy would be the 128-bit code, VEX-encoded). */
#include <immintrin.h>
#define CV_SSE3 1
#define CV_SSSE3 1
#define CV_SSE4_1 1
#define CV_SSE4_2 1
#define CV_AVX 1
#define CV_FP16 1
#define CV_AVX2 1
#define CV_FMA3 1
#define CV_CPU_DISPATCH_MODE AVX2
#define SF_ROW_NS avx2
#include "specular/row_kernels_impl.h"
