/* Per-row pixel kernels of the highlight removers, chosen once at run time for the CPU (AVX2
 * build on x86-64 CPUs that have it, otherwise the baseline build). Pixels are 8-bit with 3 or
 * 4 bytes each ([0] = 3-byte variant, [1] = 4-byte), colour in the first three bytes. */
#pragma once

#include <cstdint>

namespace sf {
namespace specular {

struct RowKernels {
  /* Shen & Cai: o = p - round(k max(Imin - T_v, 0)), T_v in 1/16 levels and k in 1/4096;
   * accumulates sum, sum of squares and max of Imin. */
  void (*msf[2])(const uint8_t *p, uint8_t *o, uint8_t *rm, int w, int tv16, int k4096,
                 int64_t &sum, int64_t &sumsq, int &max_min);
  /* Miyazaki pass 1: q = m3 / s in 8.8 fixed point (65535 where s < s_floor). */
  void (*ratio[2])(const uint8_t *p, uint16_t *q, int w, float s_floor);
  /* Miyazaki pass 2: o = p - max(m3 - qscale q_d s, 0) (kept where q_d = 65535). */
  void (*clamp[2])(const uint8_t *p, const uint16_t *qd, uint8_t *o, uint8_t *rm, int w,
                   float qscale);
  /* Intensity ratio: (Imax - Imin) * 256 + (Imid - Imin), Imax, Imin. */
  void (*feature[2])(const uint8_t *p, int w, uint16_t *idx, uint8_t *mx, uint8_t *mn);
  /* Intensity ratio: I_s = max(min(Imax - t / 256, Imin - cap / 256), 0), rounded. */
  void (*spec)(const uint16_t *t, const uint8_t *mx, const uint8_t *mn, int w, int cap256,
               uint8_t *s);
  /* o = p - s on every colour channel (saturating). */
  void (*subtract[2])(const uint8_t *p, const uint8_t *s, uint8_t *o, int w);
};

const RowKernels &rowKernels();
const char *rowKernelsName(); /* "avx2" or "baseline" */

} // namespace specular
} // namespace sf
