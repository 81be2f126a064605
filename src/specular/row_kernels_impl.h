/* The per-row SIMD kernels of the highlight removers (OpenCV universal intrinsics, 16 pixels a
 * step, scalar tails). This file is compiled twice: for the baseline target and, on x86-64,
 * for AVX2 (row_kernels_avx2.cpp), each copy in its own namespace (SF_ROW_NS, and OpenCV's
 * per-target intrinsics namespace) so that no symbol is shared; row_kernels.cpp picks one at
 * run time. Nothing from the standard library is instantiated here for the same reason. */
#ifndef SF_ROW_NS
#error "define SF_ROW_NS before including row_kernels_impl.h"
#endif

#include "specular/row_kernels.h"

#include <opencv2/core/hal/intrin.hpp>

namespace sf {
namespace specular {
namespace SF_ROW_NS {
namespace {

template <typename T> inline T imin(T a, T b) {
  return b < a ? b : a;
}
template <typename T> inline T imax(T a, T b) {
  return a < b ? b : a;
}
inline int min3(int a, int b, int c) {
  return imin(imin(a, b), c);
}
inline int max3(int a, int b, int c) {
  return imax(imax(a, b), c);
}
#if CV_SIMD
constexpr int VL = cv::v_uint8::nlanes; /* pixels per step: 16 (SSE2, NEON) or 32 (AVX2) */
#endif

/* out = in - round(k * max(Imin - T_v, 0)) for 8-bit pixels of CN channels; statistics of
 * Imin (sum, sum of squares, max) accumulated on the way. */
template <int CN>
void msfRowU8(const uint8_t *p, uint8_t *o, uint8_t *rm, int w, int tv16, int k4096, int64_t &sum,
              int64_t &sumsq, int &max_min) {
  int x = 0;
#if CV_SIMD
  const cv::v_uint16 vtv = cv::vx_setall_u16((uint16_t)tv16);
  const cv::v_uint16 vk = cv::vx_setall_u16((uint16_t)k4096);
  const cv::v_uint16 vround =
      cv::vx_setall_u16((uint16_t)(k4096 > 0 ? (32768 + k4096 / 2) / k4096 : 0));
  cv::v_uint32 vsum = cv::vx_setzero_u32();
  cv::v_int32 vsq = cv::vx_setzero_s32();
  cv::v_uint8 vmax = cv::vx_setzero_u8();
  for (; x + VL <= w; x += VL, p += VL * CN, o += VL * CN) {
    cv::v_uint8 a, b, c, d;
    if constexpr (CN == 4)
      cv::v_load_deinterleave(p, a, b, c, d);
    else
      cv::v_load_deinterleave(p, a, b, c);
    const cv::v_uint8 m = cv::v_min(cv::v_min(a, b), c);
    vmax = cv::v_max(vmax, m);
    cv::v_uint16 mlo, mhi;
    cv::v_expand(m, mlo, mhi);
    cv::v_uint32 e0, e1;
    cv::v_expand(mlo + mhi, e0, e1); /* (<= 510 per lane: no overflow) */
    vsum += e0 + e1;
    vsq += cv::v_dotprod(cv::v_reinterpret_as_s16(mlo), cv::v_reinterpret_as_s16(mlo)) +
           cv::v_dotprod(cv::v_reinterpret_as_s16(mhi), cv::v_reinterpret_as_s16(mhi));
    /* beta in 1/16 levels (saturating subtract = max(., 0)); delta = round(beta k) as
     * (beta16 + 8/k) * k4096 >> 16 with one high-half multiply. */
    const cv::v_uint16 blo = cv::v_shl<4>(mlo) - vtv, bhi = cv::v_shl<4>(mhi) - vtv;
    const cv::v_uint16 dlo = cv::v_mul_hi(blo + vround, vk);
    const cv::v_uint16 dhi = cv::v_mul_hi(bhi + vround, vk);
    const cv::v_uint8 dd = cv::v_pack(dlo, dhi);
    a = a - dd; /* saturating */
    b = b - dd;
    c = c - dd;
    if constexpr (CN == 4)
      cv::v_store_interleave(o, a, b, c, d);
    else
      cv::v_store_interleave(o, a, b, c);
    if (rm)
      cv::v_store(rm + x, dd);
  }
  sum += cv::v_reduce_sum(vsum);
  sumsq += cv::v_reduce_sum(vsq);
  max_min = imax(max_min, (int)cv::v_reduce_max(vmax));
#endif
  for (; x < w; ++x, p += CN, o += CN) {
    const int m = min3(p[0], p[1], p[2]);
    sum += m;
    sumsq += m * m;
    max_min = imax(max_min, m);
    const int beta16 = imax(0, m * 16 - tv16);
    const int rnd = k4096 > 0 ? (32768 + k4096 / 2) / k4096 : 0;
    const int dd = beta16 > 0 ? imin(255, ((beta16 + rnd) * k4096) >> 16) : 0;
    for (int c = 0; c < 3; ++c)
      o[c] = (uint8_t)imax(0, p[c] - dd);
    if (CN == 4)
      o[3] = p[3];
    if (rm)
      rm[x] = (uint8_t)dd;
  }
}

/* Per 8 pixels (one half of a 16-pixel block): 4 s^2 = (2R-G-B)^2 + 3 (G-B)^2 as two int32x4
 * and R+G+B as two float32x4. */
#if CV_SIMD
inline void mSpaceHalf(const cv::v_uint16 &r, const cv::v_uint16 &g, const cv::v_uint16 &b,
                       cv::v_float32 &s4a, cv::v_float32 &s4b, cv::v_float32 &suma,
                       cv::v_float32 &sumb) {
  const cv::v_int16 ri = cv::v_reinterpret_as_s16(r), gi = cv::v_reinterpret_as_s16(g),
                    bi = cv::v_reinterpret_as_s16(b);
  const cv::v_int16 A = ri + ri - gi - bi, B = gi - bi;
  cv::v_int16 z0, z1;
  cv::v_zip(A, B, z0, z1);
  const cv::v_int16 B3 = B + B + B;
  cv::v_int16 w0, w1;
  cv::v_zip(A, B3, w0, w1);
  s4a = cv::v_cvt_f32(cv::v_dotprod(z0, w0));
  s4b = cv::v_cvt_f32(cv::v_dotprod(z1, w1));
  const cv::v_uint16 sum = r + g + b;
  cv::v_uint32 sa, sb;
  cv::v_expand(sum, sa, sb);
  suma = cv::v_cvt_f32(cv::v_reinterpret_as_s32(sa));
  sumb = cv::v_cvt_f32(cv::v_reinterpret_as_s32(sb));
}
#endif

#if CV_SIMD
/* 1 / sqrt(x): the AVX-512 estimate (relative error below 2^-14) is used as is: q and s each
 * carry at most 6e-5 of relative error, i.e. under 0.02 levels in q_d s (<= 255); elsewhere
 * OpenCV's estimate with one Newton step (the 12-bit SSE/AVX estimate alone would be 0.1 levels).
 */
inline cv::v_float32 invSqrt(const cv::v_float32 &x) {
#if CV_AVX_512F
  return cv::v_float32(_mm512_rsqrt14_ps(x.val));
#else
  return cv::v_invsqrt(x);
#endif
}
#endif

template <int CN>
void ratioRowU8(const uint8_t *p, uint16_t *q, float *m3, float *ncs, int w, float s_floor,
                float qfix, float qscale) {
  int x = 0;
#if CV_SIMD
  /* q = m3 / s * qfix = (sum / 3) * qfix / (sqrt(4 s^2) / 2); -qscale s = -qscale / 2 sqrt(4 s^2)
   */
  constexpr int VL4 = cv::v_float32::nlanes;
  const cv::v_float32 vscale = cv::vx_setall_f32(2.0f * qfix / 3.0f);
  const cv::v_float32 vfloor = cv::vx_setall_f32(4 * s_floor * s_floor);
  const cv::v_float32 vmaxq = cv::vx_setall_f32(65534.0f);
  const cv::v_float32 vnone = cv::vx_setall_f32(65535.0f);
  const cv::v_float32 vthird = cv::vx_setall_f32(1.0f / 3.0f);
  const cv::v_float32 vncs = cv::vx_setall_f32(-0.5f * qscale);
  for (; x + VL <= w; x += VL, p += VL * CN) {
    cv::v_uint8 a, b, c, d;
    if constexpr (CN == 4)
      cv::v_load_deinterleave(p, a, b, c, d);
    else
      cv::v_load_deinterleave(p, a, b, c);
    cv::v_uint16 al, ah, bl, bh, cl, ch;
    cv::v_expand(a, al, ah);
    cv::v_expand(b, bl, bh);
    cv::v_expand(c, cl, ch);
    cv::v_float32 s4[4], sm[4];
    mSpaceHalf(al, bl, cl, s4[0], s4[1], sm[0], sm[1]);
    mSpaceHalf(ah, bh, ch, s4[2], s4[3], sm[2], sm[3]);
    cv::v_int32 qi[4];
    for (int i = 0; i < 4; ++i) {
      const cv::v_float32 inv = invSqrt(cv::v_max(s4[i], cv::vx_setall_f32(1e-6f)));
      cv::v_float32 v = sm[i] * vscale * inv;
      v = cv::v_select(s4[i] >= vfloor, cv::v_min(v, vmaxq), vnone);
      qi[i] = cv::v_round(v);
      cv::v_store(m3 + x + i * VL4, sm[i] * vthird);
      cv::v_store(ncs + x + i * VL4, s4[i] * inv * vncs);
    }
    cv::v_store(q + x, cv::v_pack_u(qi[0], qi[1]));
    cv::v_store(q + x + VL / 2, cv::v_pack_u(qi[2], qi[3]));
  }
#endif
  for (; x < w; ++x, p += CN) {
    const float A = 2.0f * p[0] - p[1] - p[2], B = (float)p[1] - p[2];
    const float s4 = A * A + 3 * B * B;
    const int sum = p[0] + p[1] + p[2];
    m3[x] = sum * (1.0f / 3.0f);
    ncs[x] = -0.5f * qscale * __builtin_sqrtf(s4);
    q[x] = s4 >= 4 * s_floor * s_floor
               ? (uint16_t)imin(65534.0f, __builtin_nearbyintf(sum * (2.0f * qfix / 3.0f) /
                                                               __builtin_sqrtf(s4)))
               : 65535;
  }
}

#if CV_SIMD
/* The removed amount of VL pixels: max(m3 - qscale q_d s, 0) rounded (one multiply-add per
 * pixel from the float planes), 0 where q_d = 65535 (no voter in the window). */
inline cv::v_uint8 clampBlock(const float *m3, const float *ncs, const uint16_t *qd) {
  constexpr int VL4 = cv::v_float32::nlanes;
  const cv::v_float32 vzero = cv::vx_setzero_f32();
  const cv::v_uint16 vnone = cv::vx_setall_u16(65535);
  cv::v_int32 di[4];
  cv::v_uint16 voter[2];
  for (int h = 0; h < 2; ++h) {
    const cv::v_uint16 q16 = cv::vx_load(qd + h * VL / 2);
    voter[h] = q16 != vnone;
    cv::v_uint32 qu[2];
    cv::v_expand(q16, qu[0], qu[1]);
    for (int i = 0; i < 2; ++i) {
      const int k = 2 * h + i;
      const cv::v_float32 qf = cv::v_cvt_f32(cv::v_reinterpret_as_s32(qu[i]));
      const cv::v_float32 dv = cv::v_fma(qf, cv::vx_load(ncs + k * VL4), cv::vx_load(m3 + k * VL4));
      di[k] = cv::v_round(cv::v_max(dv, vzero));
    }
  }
  return cv::v_pack(cv::v_pack_u(di[0], di[1]), cv::v_pack_u(di[2], di[3])) &
         cv::v_pack(voter[0], voter[1]);
}
#endif

inline uint8_t clampOne(float m3, float ncs, int qd) {
  const float dv = qd == 65535 ? 0.0f : imax(0.0f, m3 + (float)qd * ncs);
  return (uint8_t)imin(255, (int)__builtin_nearbyintf(dv));
}

/* d = max(m3 - qscale q_d s, 0) from the planes; 0 where q_d = 65535. */
void clampPlanar(const float *m3, const float *ncs, const uint16_t *qd, int w, uint8_t *dd) {
  int x = 0;
#if CV_SIMD
  for (; x + VL <= w; x += VL)
    cv::v_store(dd + x, clampBlock(m3 + x, ncs + x, qd + x));
#endif
  for (; x < w; ++x)
    dd[x] = clampOne(m3[x], ncs[x], qd[x]);
}

/* The same, and o = p - d on every colour channel in one go (the fourth byte is kept). */
template <int CN>
void clampSubtractRow(const uint8_t *p, const float *m3, const float *ncs, const uint16_t *qd,
                      int w, uint8_t *dd, uint8_t *o) {
  int x = 0;
#if CV_SIMD
  uint8_t rep[CN * VL];
  const cv::v_uint8 zero = cv::vx_setzero_u8();
  for (; x + VL <= w; x += VL, p += VL * CN, o += VL * CN) {
    const cv::v_uint8 d = clampBlock(m3 + x, ncs + x, qd + x);
    cv::v_store(dd + x, d);
    if constexpr (CN == 4)
      cv::v_store_interleave(rep, d, d, d, zero);
    else
      cv::v_store_interleave(rep, d, d, d);
    for (int k = 0; k < CN; ++k)
      cv::v_store(o + k * VL, cv::vx_load(p + k * VL) - cv::vx_load(rep + k * VL));
  }
  (void)zero;
#endif
  for (; x < w; ++x, p += CN, o += CN) {
    dd[x] = clampOne(m3[x], ncs[x], qd[x]);
    for (int c = 0; c < 3; ++c)
      o[c] = (uint8_t)imax(0, p[c] - dd[x]);
    if (CN == 4)
      o[3] = p[3];
  }
}

/* Clipped cores: m[x] = 255 where min(R,G,B) >= level, else 0; returns their number and
 * widens [*x0, *x1] to the first and last such x. */
template <int CN> int coreRow(const uint8_t *p, int w, int level, uint8_t *m, int *x0, int *x1) {
  int x = 0, n = 0;
#if CV_SIMD
  const cv::v_uint8 vl = cv::vx_setall_u8((uint8_t)level);
  const cv::v_uint8 one = cv::vx_setall_u8(1);
  for (; x + VL <= w; x += VL, p += VL * CN) {
    cv::v_uint8 a, b, c, d;
    if constexpr (CN == 4)
      cv::v_load_deinterleave(p, a, b, c, d);
    else
      cv::v_load_deinterleave(p, a, b, c);
    const cv::v_uint8 k = cv::v_min(cv::v_min(a, b), c) >= vl;
    cv::v_store(m + x, k);
    if (cv::v_check_any(k)) { /* rare: find the extent and count in this block */
      n += (int)cv::v_reduce_sum(k & one);
      for (int i = 0; i < VL; ++i)
        if (m[x + i]) {
          *x0 = imin(*x0, x + i);
          *x1 = imax(*x1, x + i);
        }
    }
  }
#endif
  for (; x < w; ++x, p += CN) {
    const bool k = min3(p[0], p[1], p[2]) >= level;
    m[x] = k ? 255 : 0;
    if (k) {
      ++n;
      *x0 = imin(*x0, x);
      *x1 = imax(*x1, x);
    }
  }
  return n;
}

/* m[x] = 255 where rm[x] >= thr, else 0; returns the number of 255s. */
int maskRow(const uint8_t *rm, int thr, uint8_t *m, int w) {
  int x = 0, n = 0;
#if CV_SIMD
  const cv::v_uint8 vt = cv::vx_setall_u8((uint8_t)thr);
  const cv::v_uint8 one = cv::vx_setall_u8(1);
  cv::v_uint8 cnt = cv::vx_setzero_u8();
  int blocks = 0;
  for (; x + VL <= w; x += VL) {
    const cv::v_uint8 c = cv::vx_load(rm + x) >= vt;
    cv::v_store(m + x, c);
    cnt += c & one;
    if (++blocks == 255) { /* flush before a byte lane can overflow */
      n += (int)cv::v_reduce_sum(cnt);
      cnt = cv::vx_setzero_u8();
      blocks = 0;
    }
  }
  n += (int)cv::v_reduce_sum(cnt);
#endif
  for (; x < w; ++x) {
    m[x] = rm[x] >= thr ? 255 : 0;
    n += rm[x] >= thr;
  }
  return n;
}

/* Writes m[x] into byte 3 of each 4-byte pixel (the alpha of RGBA/BGRA). */
void alphaRow(uint8_t *p, const uint8_t *m, int w) {
  int x = 0;
#if CV_SIMD && defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  /* byte 3 of a pixel is the top byte of its little-endian 32-bit word */
  constexpr int VL32 = cv::v_uint32::nlanes;
  const cv::v_uint32 keep = cv::vx_setall_u32(0x00FFFFFFu);
  for (; x + VL <= w; x += VL) {
    cv::v_uint16 lo, hi;
    cv::v_expand(cv::vx_load(m + x), lo, hi);
    cv::v_uint32 e[4];
    cv::v_expand(lo, e[0], e[1]);
    cv::v_expand(hi, e[2], e[3]);
    for (int k = 0; k < 4; ++k) {
      uint32_t *q = reinterpret_cast<uint32_t *>(p + 4 * (x + k * VL32));
      cv::v_store(q, (cv::vx_load(q) & keep) | cv::v_shl<24>(e[k]));
    }
  }
#endif
  for (; x < w; ++x)
    p[4 * x + 3] = m[x];
}

/* Window minima with the window length known at compile time (unrolled: the loads of one
 * vector step are independent); K = 0 takes the length kr at run time, for the rare long
 * windows. */
template <int K> void hminRowK(const uint16_t *p, uint16_t *o, int w, int kr = K) {
  const int k = K > 0 ? K : kr;
  int x = 0;
#if CV_SIMD
  constexpr int VL16 = cv::v_uint16::nlanes;
  for (; x + VL16 <= w; x += VL16) {
    cv::v_uint16 m = cv::vx_load(p + x);
#pragma GCC unroll 16 /* -O2 keeps the constant-length loop otherwise (4 instructions a step) */
    for (int i = 1; i < k; ++i)
      m = cv::v_min(m, cv::vx_load(p + x + i));
    cv::v_store(o + x, m);
  }
#endif
  for (; x < w; ++x) {
    uint16_t m = p[x];
    for (int i = 1; i < k; ++i)
      m = imin(m, p[x + i]);
    o[x] = m;
  }
}

template <int N> void vminRowN(const uint16_t *const *rows, uint16_t *o, int w) {
  const uint16_t *r[N];
  for (int i = 0; i < N; ++i)
    r[i] = rows[i];
  int x = 0;
#if CV_SIMD
  constexpr int VL16 = cv::v_uint16::nlanes;
  for (; x + VL16 <= w; x += VL16) {
    cv::v_uint16 m = cv::vx_load(r[0] + x);
#pragma GCC unroll 16
    for (int i = 1; i < N; ++i)
      m = cv::v_min(m, cv::vx_load(r[i] + x));
    cv::v_store(o + x, m);
  }
#endif
  for (; x < w; ++x) {
    uint16_t m = r[0][x];
    for (int i = 1; i < N; ++i)
      m = imin(m, r[i][x]);
    o[x] = m;
  }
}

void hminRow16(const uint16_t *p, uint16_t *o, int w, int k) {
  switch (k) {
  case 1:
    return hminRowK<1>(p, o, w);
  case 3:
    return hminRowK<3>(p, o, w);
  case 5:
    return hminRowK<5>(p, o, w);
  case 7:
    return hminRowK<7>(p, o, w);
  case 9:
    return hminRowK<9>(p, o, w);
  case 11:
    return hminRowK<11>(p, o, w);
  default:
    break;
  }
  hminRowK<0>(p, o, w, k); /* longer windows (radius above 5) */
}

void vminRow16(const uint16_t *const *rows, int n, uint16_t *o, int w) {
  switch (n) {
#define SF_VMIN_CASE(N)                                                                            \
  case N:                                                                                          \
    return vminRowN<N>(rows, o, w);
    SF_VMIN_CASE(1)
    SF_VMIN_CASE(2)
    SF_VMIN_CASE(3)
    SF_VMIN_CASE(4)
    SF_VMIN_CASE(5)
    SF_VMIN_CASE(6)
    SF_VMIN_CASE(7)
    SF_VMIN_CASE(8)
    SF_VMIN_CASE(9)
    SF_VMIN_CASE(10)
    SF_VMIN_CASE(11)
#undef SF_VMIN_CASE
  default:
    break;
  }
  /* taller windows: the first 11 rows, then fold in the rest 11 at a time via o itself */
  vminRowN<11>(rows, o, w);
  for (int i = 11; i < n; i += 10) {
    const uint16_t *r[11];
    r[0] = o;
    int m = 1;
    for (int j = i; j < n && m < 11; ++j)
      r[m++] = rows[j];
    for (; m < 11; ++m)
      r[m] = o; /* pad with o: min(o, o) = o */
    vminRowN<11>(r, o, w);
  }
}

template <int N>
void vmin2RowN(const uint16_t *const *rows, const uint16_t *top, const uint16_t *bottom,
               uint16_t *o0, uint16_t *o1, int w) {
  const uint16_t *r[N];
  for (int i = 0; i < N; ++i)
    r[i] = rows[i];
  int x = 0;
#if CV_SIMD
  constexpr int VL16 = cv::v_uint16::nlanes;
  for (; x + VL16 <= w; x += VL16) {
    cv::v_uint16 m = cv::vx_load(r[0] + x);
#pragma GCC unroll 16
    for (int i = 1; i < N; ++i)
      m = cv::v_min(m, cv::vx_load(r[i] + x));
    cv::v_store(o0 + x, cv::v_min(m, cv::vx_load(top + x)));
    cv::v_store(o1 + x, cv::v_min(m, cv::vx_load(bottom + x)));
  }
#endif
  for (; x < w; ++x) {
    uint16_t m = r[0][x];
    for (int i = 1; i < N; ++i)
      m = imin(m, r[i][x]);
    o0[x] = imin(m, top[x]);
    o1[x] = imin(m, bottom[x]);
  }
}

void vmin2Row16(const uint16_t *const *rows, int n, const uint16_t *top, const uint16_t *bottom,
                uint16_t *o0, uint16_t *o1, int w) {
  switch (n) {
#define SF_VMIN2_CASE(N)                                                                           \
  case N:                                                                                          \
    return vmin2RowN<N>(rows, top, bottom, o0, o1, w);
    SF_VMIN2_CASE(1)
    SF_VMIN2_CASE(2)
    SF_VMIN2_CASE(3)
    SF_VMIN2_CASE(4)
    SF_VMIN2_CASE(5)
    SF_VMIN2_CASE(6)
    SF_VMIN2_CASE(7)
    SF_VMIN2_CASE(8)
    SF_VMIN2_CASE(9)
    SF_VMIN2_CASE(10)
    SF_VMIN2_CASE(11)
    SF_VMIN2_CASE(12)
#undef SF_VMIN2_CASE
  default:
    break;
  }
}

template <int CN>
void featureRow(const uint8_t *p, int w, uint16_t *idx, uint8_t *mx, uint8_t *mn) {
  int x = 0;
#if CV_SIMD
  for (; x + VL <= w; x += VL, p += VL * CN) {
    cv::v_uint8 a, b, c, d;
    if constexpr (CN == 4)
      cv::v_load_deinterleave(p, a, b, c, d);
    else
      cv::v_load_deinterleave(p, a, b, c);
    const cv::v_uint8 m = cv::v_min(cv::v_min(a, b), c), M = cv::v_max(cv::v_max(a, b), c);
    cv::v_uint16 al, ah, bl, bh, cl, ch, ml, mh, Ml, Mh;
    cv::v_expand(a, al, ah);
    cv::v_expand(b, bl, bh);
    cv::v_expand(c, cl, ch);
    cv::v_expand(m, ml, mh);
    cv::v_expand(M, Ml, Mh);
    /* dmid = a + b + c - 2 m - M;  idx = (M - m) << 8 | dmid */
    const cv::v_uint16 il = cv::v_shl<8>(Ml - ml) + (al + bl + cl - ml - ml - Ml);
    const cv::v_uint16 ih = cv::v_shl<8>(Mh - mh) + (ah + bh + ch - mh - mh - Mh);
    cv::v_store(idx + x, il);
    cv::v_store(idx + x + VL / 2, ih);
    cv::v_store(mx + x, M);
    cv::v_store(mn + x, m);
  }
#endif
  for (; x < w; ++x, p += CN) {
    const int m = min3(p[0], p[1], p[2]), M = max3(p[0], p[1], p[2]);
    idx[x] = (uint16_t)((M - m) * 256 + (p[0] + p[1] + p[2] - 2 * m - M));
    mx[x] = (uint8_t)M;
    mn[x] = (uint8_t)m;
  }
}

/* I_s = max(min(Imax - Q_d range, Imin - mu), 0) from the gathered table values (8.8). */
void specRow(const uint16_t *t, const uint8_t *mx, const uint8_t *mn, int w, int cap256,
             uint8_t *s) {
  int x = 0;
#if CV_SIMD
  const cv::v_uint16 vcap = cv::vx_setall_u16((uint16_t)cap256);
  const cv::v_uint16 vhalf = cv::vx_setall_u16(128);
  for (; x + VL <= w; x += VL) {
    cv::v_uint16 Ml, Mh, ml, mh;
    cv::v_expand(cv::vx_load(mx + x), Ml, Mh);
    cv::v_expand(cv::vx_load(mn + x), ml, mh);
    /* saturating subtractions: negative -> 0 */
    const cv::v_uint16 lo =
        cv::v_min(cv::v_shl<8>(Ml) - cv::vx_load(t + x), cv::v_shl<8>(ml) - vcap);
    const cv::v_uint16 hi =
        cv::v_min(cv::v_shl<8>(Mh) - cv::vx_load(t + x + VL / 2), cv::v_shl<8>(mh) - vcap);
    cv::v_store(s + x, cv::v_pack(cv::v_shr<8>(lo + vhalf), cv::v_shr<8>(hi + vhalf)));
  }
#endif
  for (; x < w; ++x) {
    const int v = imin(mx[x] * 256 - (int)t[x], mn[x] * 256 - cap256);
    s[x] = v > 0 ? (uint8_t)((v + 128) >> 8) : 0;
  }
}

template <int CN> void subtractRow(const uint8_t *p, const uint8_t *s, uint8_t *o, int w) {
  int x = 0;
#if CV_SIMD
  /* Broadcast s to the colour bytes of each pixel once (0 to the fourth byte), then subtract
   * byte-wise: one interleave instead of a deinterleave and an interleave. */
  uint8_t rep[CN * VL];
  const cv::v_uint8 zero = cv::vx_setzero_u8();
  for (; x + VL <= w; x += VL, p += VL * CN, o += VL * CN) {
    const cv::v_uint8 dd = cv::vx_load(s + x);
    if constexpr (CN == 4)
      cv::v_store_interleave(rep, dd, dd, dd, zero);
    else
      cv::v_store_interleave(rep, dd, dd, dd);
    for (int k = 0; k < CN; ++k)
      cv::v_store(o + k * VL, cv::vx_load(p + k * VL) - cv::vx_load(rep + k * VL));
  }
  (void)zero;
#endif
  for (; x < w; ++x, p += CN, o += CN) {
    for (int c = 0; c < 3; ++c)
      o[c] = (uint8_t)imax(0, p[c] - s[x]);
    if (CN == 4)
      o[3] = p[3];
  }
}

} // namespace

extern const RowKernels kKernels;
const RowKernels kKernels = {
    {msfRowU8<3>, msfRowU8<4>},
    {ratioRowU8<3>, ratioRowU8<4>},
    clampPlanar,
    {clampSubtractRow<3>, clampSubtractRow<4>},
    alphaRow,
    maskRow,
    {coreRow<3>, coreRow<4>},
    hminRow16,
    vminRow16,
    vmin2Row16,
    {featureRow<3>, featureRow<4>},
    specRow,
    {subtractRow<3>, subtractRow<4>},
};

} // namespace SF_ROW_NS
} // namespace specular
} // namespace sf
