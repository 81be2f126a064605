/* The AVX2 build of the row kernels (compiled with -mavx2 -mfma, see meson.build). */
#define CV_CPU_DISPATCH_MODE AVX2
#define SF_ROW_NS avx2
#include "specular/row_kernels_impl.h"
