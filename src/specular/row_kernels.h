/* Per-row pixel kernels of the highlight removers, chosen once at run time for the CPU (the
 * AVX-512 or AVX2 build on x86-64 CPUs that have it, otherwise the baseline build). Pixels are
 * 8-bit with 3 or 4 bytes each ([0] = 3-byte variant, [1] = 4-byte), colour in the first three
 * bytes. */
#pragma once

#include <cstdint>

namespace sf {
namespace specular {

struct RowKernels {
  /* Shen & Cai: o = p - round(k max(Imin - T_v, 0)), T_v in 1/16 levels and k in 1/4096;
   * accumulates sum, sum of squares and max of Imin. */
  void (*msf[2])(const uint8_t *p, uint8_t *o, uint8_t *rm, int w, int tv16, int k4096,
                 int64_t &sum, int64_t &sumsq, int &max_min);
  /* Miyazaki pass 1: q = m3 / s in fixed point (qfix units per unit, at most 65534; 65535
   * where s < s_floor), and as floats m3 = (R+G+B) / 3 and ncs = -qscale s, planar. */
  void (*ratio[2])(const uint8_t *p, uint16_t *q, float *m3, float *ncs, int w, float s_floor,
                   float qfix, float qscale);
  /* Miyazaki pass 2: the removed amount max(m3 + q_d ncs, 0), rounded (0 where q_d = 65535). */
  void (*clamp)(const float *m3, const float *ncs, const uint16_t *qd, int w, uint8_t *dd);
  /* Miyazaki pass 2 fused with the subtraction: dd as clamp, o = p - dd. */
  void (*clampSubtract[2])(const uint8_t *p, const float *m3, const float *ncs, const uint16_t *qd,
                           int w, uint8_t *dd, uint8_t *o);
  /* Byte 3 of each 4-byte pixel = m[x] (the highlight mask into the alpha of RGBA/BGRA). */
  void (*alpha)(uint8_t *p, const uint8_t *m, int w);
  /* m = 255 where rm >= thr, else 0; returns the count of 255s. */
  int (*mask)(const uint8_t *rm, int thr, uint8_t *m, int w);
  /* Clipped cores: m = 255 where min(R,G,B) >= level; returns the count and widens [x0, x1]
   * to the first and last core pixel of the row. */
  int (*cores[2])(const uint8_t *p, int w, int level, uint8_t *m, int *x0, int *x1);
  /* Miyazaki's window minimum, separable: o[x] = min(p[x .. x + k - 1]) (p padded by the
   * caller), and o[x] = min over the n rows. */
  void (*hmin16)(const uint16_t *p, uint16_t *o, int w, int k);
  void (*vmin16)(const uint16_t *const *rows, int n, uint16_t *o, int w);
  /* Two vertically adjacent windows at once: c = min over the n shared rows (1 <= n <= 12),
   * o0 = min(c, top), o1 = min(c, bottom). */
  void (*vmin2)(const uint16_t *const *rows, int n, const uint16_t *top, const uint16_t *bottom,
                uint16_t *o0, uint16_t *o1, int w);
  /* Intensity ratio: (Imax - Imin) * 256 + (Imid - Imin), Imax, Imin. */
  void (*feature[2])(const uint8_t *p, int w, uint16_t *idx, uint8_t *mx, uint8_t *mn);
  /* Intensity ratio: I_s = max(min(Imax - t / 256, Imin - cap / 256), 0), rounded. */
  void (*spec)(const uint16_t *t, const uint8_t *mx, const uint8_t *mn, int w, int cap256,
               uint8_t *s);
  /* o = p - s on every colour channel (saturating). */
  void (*subtract[2])(const uint8_t *p, const uint8_t *s, uint8_t *o, int w);
};

const RowKernels &rowKernels();
const char *rowKernelsName(); /* "avx512", "avx2" or "baseline" */

} // namespace specular
} // namespace sf
