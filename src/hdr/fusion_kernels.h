/* Full-size row kernels of the exposure fusion (and the thumbnail accumulation of the pair
 * analysis), chosen once at run time for the CPU: an AVX2 build on x86-64 CPUs that have it
 * (32 pixels a step), otherwise the baseline build (SSE2 on x86-64, 16 pixels a step). Both
 * builds compute the same integer maths, so their outputs are bit-identical (tested).
 * SF_HDR_KERNELS=baseline in the environment forces the portable build (for comparisons). */
#pragma once

#include <cstdint>

namespace sf {
namespace hdr {

/* Fixed-point clip guard of the fusion: a long pixel's weight fades from full at fade start
 * (g1 - range) to 0 at g1 (levels of its max channel). */
struct GuardParams {
  int g1;    /* level where a long pixel's weight reaches 0 */
  int range; /* g1 - fade start */
  int gk;    /* floor(32767 / range): (g1 - v) * gk >> 8 is the guard in 1/128 */
};

struct FusionKernels {
  /* One full-size output row. AI, DI: A (1/128) and D (quarter levels) interleaved like the
   * pixels (padding: A = 128, D = 0) on the thumbnail rows above (0) and below (1), mixed
   * with weight t / 256 (t in 0..255) on the fly; M (1/128) and G0..2 (quarter levels)
   * planar, already interpolated. [0] = 3 bytes per pixel, [1] = 4 bytes with colour first,
   * [2] = 4 bytes with colour from byte 1. */
  void (*fuse[3])(const uint8_t *l, const uint8_t *s, uint8_t *o, int w, const int16_t *AI0,
                  const int16_t *AI1, const int16_t *DI0, const int16_t *DI1, int t,
                  const int16_t *M, const int16_t *const *G, const GuardParams &gp);
  /* dst = a + ((b - a) t) >> 8 for t in 0..255 (n values). */
  void (*lerp)(const int16_t *a, const int16_t *b, int t, int16_t *dst, int n);
  /* A (padding 128) and D0..2 (padding 0) planes into the pixel layout; [k] as for fuse. */
  void (*interleave[3])(const int16_t *A, const int16_t *const *D, int16_t *AI, int16_t *DI, int w);
  /* acc[i] += src[i] for n bytes, widened to 16 bits. */
  void (*accumulate)(const uint8_t *src, uint16_t *acc, int n);
};

const FusionKernels &fusionKernels();
const char *fusionKernelsName(); /* "avx2" or "baseline" */
/* Both builds, for the equality test (avx2 is null when not built or not supported). */
const FusionKernels &fusionKernelsBaseline();
const FusionKernels *fusionKernelsAvx2();

} // namespace hdr
} // namespace sf
