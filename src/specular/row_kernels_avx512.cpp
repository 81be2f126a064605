/* The AVX-512 build of the row kernels (compiled with -mavx512f/bw/dq/vl/cd, see meson.build),
 * 64 pixels a step. As for the AVX2 copy, OpenCV's headers only enable SSE2 outside its own
 * build, so the switches that select its 512-bit universal intrinsics are set here. */
#include <immintrin.h>
#define CV_SSE3 1
#define CV_SSSE3 1
#define CV_SSE4_1 1
#define CV_SSE4_2 1
#define CV_AVX 1
#define CV_FP16 1
#define CV_AVX2 1
#define CV_FMA3 1
#define CV_AVX_512F 1
#define CV_AVX_512BW 1
#define CV_AVX_512DQ 1
#define CV_AVX_512VL 1
#define CV_AVX_512CD 1
#define CV_AVX512_SKX 1
#define CV_CPU_DISPATCH_MODE AVX512_SKX
#define SF_ROW_NS avx512
#include "specular/row_kernels_impl.h"
