/* The fusion row kernels (OpenCV universal intrinsics of the widest enabled width, scalar
 * tails). Compiled twice: for the baseline target (fusion_kernels.cpp) and, on x86-64, for
 * AVX2 (fusion_kernels_avx2.cpp), each copy in its own namespace (SF_FUSION_NS, and OpenCV's
 * per-target intrinsics namespace) so that no symbol is shared. Nothing from the standard
 * library is instantiated here for the same reason (an AVX2 copy of an inline template could
 * be the one the linker keeps). */
#ifndef SF_FUSION_NS
#error "define SF_FUSION_NS before including fusion_kernels_impl.h"
#endif

#include "hdr/fusion_kernels.h"

#include <opencv2/core/hal/intrin.hpp>
#if defined(SF_FUSION_AVX2)
#include <immintrin.h>
#endif

namespace sf {
namespace hdr {
namespace SF_FUSION_NS {
namespace {

inline int imin(int a, int b) {
  return b < a ? b : a;
}
inline int imax(int a, int b) {
  return a < b ? b : a;
}
inline int iclamp(int v, int lo, int hi) {
  return imin(imax(v, lo), hi);
}

inline int guardOf(int vmax, const GuardParams &g) {
  const int gd = iclamp(g.g1 - vmax, 0, g.range);
  return gd >= g.range ? 128 : (gd * g.gk) >> 8;
}

/* The per-pixel maths (the SIMD paths compute exactly this). */
template <int NCH, int OFF>
inline void fusePixel(const uint8_t *l, const uint8_t *s, uint8_t *o, int A, int M, const int *d,
                      const int *G, const GuardParams &gp) {
  const int l0 = l[OFF], l1 = l[OFF + 1], l2 = l[OFF + 2];
  const int g = guardOf(imax(l0, imax(l1, l2)), gp);
  const int gm = g + ((M * (128 - g)) >> 7);
  const int a = (A * gm) >> 7;
  const int lv[3] = {l0, l1, l2};
  /* the weight taken from a clipped long pixel moves to the short one's detail: the base
   * stays the pyramid blend, (A - a) G restores it (G = long - short thumbnail) */
  const int ada = (A - a) << 7;
  for (int c = 0; c < 3; ++c) {
    const int sv = s[OFF + c];
    const int off4 = d[c] + ((ada * (G[c] << 2)) >> 16);
    const int v = sv + ((a * (lv[c] - sv) + 64) >> 7) + ((off4 + 2) >> 2);
    o[OFF + c] = static_cast<uint8_t>(iclamp(v, 0, 255));
  }
  if (NCH == 4)
    o[OFF == 0 ? 3 : 0] = l[OFF == 0 ? 3 : 0];
}

#if CV_SIMD
constexpr int VL = cv::v_uint8::nlanes; /* pixels per step: 16 (SSE2, NEON) or 32 (AVX2) */
constexpr int HL = cv::v_int16::nlanes; /* VL / 2 */

inline cv::v_int16 fuseChannel(const cv::v_int16 &a, const cv::v_int16 &ada, const cv::v_int16 &l,
                               const cv::v_int16 &s, const cv::v_int16 &d, const cv::v_int16 &g) {
  const cv::v_int16 c64 = cv::vx_setall_s16(64), c2 = cv::vx_setall_s16(2);
  const cv::v_int16 t = cv::v_shr<7>(cv::v_mul_wrap(a, l - s) + c64);
  const cv::v_int16 off4 = d + cv::v_mul_hi(ada, cv::v_shl<2>(g));
  return s + t + cv::v_shr<2>(off4 + c2);
}

inline cv::v_int16 effectiveWeight(const cv::v_int16 &vmax, const cv::v_int16 &A,
                                   const cv::v_int16 &M, const GuardParams &gp) {
  const cv::v_int16 zero = cv::vx_setzero_s16(), c128 = cv::vx_setall_s16(128);
  const cv::v_int16 range = cv::vx_setall_s16(static_cast<short>(gp.range));
  cv::v_int16 gd = cv::vx_setall_s16(static_cast<short>(gp.g1)) - vmax;
  gd = cv::v_min(cv::v_max(gd, zero), range);
  cv::v_int16 g = cv::v_shr<8>(cv::v_reinterpret_as_s16(
      cv::v_mul_wrap(cv::v_reinterpret_as_u16(gd), cv::vx_setall_u16(static_cast<ushort>(gp.gk)))));
  g = cv::v_select(gd >= range, c128, g);
  const cv::v_int16 gm = g + cv::v_shr<7>(cv::v_mul_wrap(M, c128 - g));
  return cv::v_shr<7>(cv::v_mul_wrap(A, gm));
}

/* Colour channel c (0..2) of HL interleaved int16 pixels. */
template <int NCH, int OFF> inline cv::v_int16 channelOf(const int16_t *p, int c) {
  cv::v_uint16 v[4];
  if (NCH == 3)
    cv::v_load_deinterleave(reinterpret_cast<const ushort *>(p), v[0], v[1], v[2]);
  else
    cv::v_load_deinterleave(reinterpret_cast<const ushort *>(p), v[0], v[1], v[2], v[3]);
  return cv::v_reinterpret_as_s16(v[OFF + c]);
}

/* VL pixels near clipping: the full per-pixel maths (as fusePixel). */
template <int NCH, int OFF>
inline void fuseChunkSlow(const uint8_t *l, const uint8_t *s, uint8_t *o, const int16_t *AI,
                          const int16_t *DI, const int16_t *M, const int16_t *const *G,
                          const GuardParams &gp) {
  cv::v_uint8 lc[4], sc[4];
  if (NCH == 3) {
    cv::v_load_deinterleave(l, lc[0], lc[1], lc[2]);
    cv::v_load_deinterleave(s, sc[0], sc[1], sc[2]);
  } else {
    cv::v_load_deinterleave(l, lc[0], lc[1], lc[2], lc[3]);
    cv::v_load_deinterleave(s, sc[0], sc[1], sc[2], sc[3]);
  }
  const cv::v_uint8 vmax8 = cv::v_max(lc[OFF], cv::v_max(lc[OFF + 1], lc[OFF + 2]));
  cv::v_uint16 vm_lo, vm_hi;
  cv::v_expand(vmax8, vm_lo, vm_hi);
  const cv::v_int16 A_lo = channelOf<NCH, OFF>(AI, 0), A_hi = channelOf<NCH, OFF>(AI + HL * NCH, 0);
  const cv::v_int16 a_lo =
      effectiveWeight(cv::v_reinterpret_as_s16(vm_lo), A_lo, cv::vx_load(M), gp);
  const cv::v_int16 a_hi =
      effectiveWeight(cv::v_reinterpret_as_s16(vm_hi), A_hi, cv::vx_load(M + HL), gp);
  const cv::v_int16 ada_lo = cv::v_shl<7>(A_lo - a_lo), ada_hi = cv::v_shl<7>(A_hi - a_hi);
  cv::v_uint8 oc[4];
  for (int c = 0; c < 3; ++c) {
    cv::v_uint16 l_lo, l_hi, s_lo, s_hi;
    cv::v_expand(lc[OFF + c], l_lo, l_hi);
    cv::v_expand(sc[OFF + c], s_lo, s_hi);
    const cv::v_int16 r_lo =
        fuseChannel(a_lo, ada_lo, cv::v_reinterpret_as_s16(l_lo), cv::v_reinterpret_as_s16(s_lo),
                    channelOf<NCH, OFF>(DI, c), cv::vx_load(G[c]));
    const cv::v_int16 r_hi =
        fuseChannel(a_hi, ada_hi, cv::v_reinterpret_as_s16(l_hi), cv::v_reinterpret_as_s16(s_hi),
                    channelOf<NCH, OFF>(DI + HL * NCH, c), cv::vx_load(G[c] + HL));
    oc[OFF + c] = cv::v_pack_u(r_lo, r_hi);
  }
  if (NCH == 3) {
    cv::v_store_interleave(o, oc[0], oc[1], oc[2]);
  } else {
    oc[OFF == 0 ? 3 : 0] = lc[OFF == 0 ? 3 : 0];
    cv::v_store_interleave(o, oc[0], oc[1], oc[2], oc[3]);
  }
}
#endif

inline int lerpValue(int a, int b, int t7) {
  return static_cast<int16_t>(a + (((2 * (b - a)) * t7) >> 16));
}

#if CV_SIMD
inline cv::v_int16 lerpVec(const int16_t *a, const int16_t *b, const cv::v_int16 &vt) {
  const cv::v_int16 va = cv::vx_load(a);
  return va + cv::v_mul_hi(cv::v_shl<1>(cv::vx_load(b) - va), vt);
}

/* VL pixels near clipping: A and D interpolated into a small buffer, then per pixel. */
template <int NCH, int OFF>
inline void fuseChunkSlowLerp(const uint8_t *l, const uint8_t *s, uint8_t *o, const int16_t *AI0,
                              const int16_t *AI1, const int16_t *DI0, const int16_t *DI1,
                              const cv::v_int16 &vt, const int16_t *M, const int16_t *const *G,
                              const GuardParams &gp) {
  int16_t ai[VL * NCH], di[VL * NCH];
  for (int i = 0; i < VL * NCH; i += HL) {
    cv::v_store(ai + i, lerpVec(AI0 + i, AI1 + i, vt));
    cv::v_store(di + i, lerpVec(DI0 + i, DI1 + i, vt));
  }
  fuseChunkSlow<NCH, OFF>(l, s, o, ai, di, M, G, gp);
}
#endif

#if defined(SF_FUSION_AVX2) && CV_SIMD
/* 32 pixels without clipping, 256-bit (OpenCV's universal intrinsics stay 128-bit outside
 * OpenCV's own build, so the wide fast path is written with AVX2 intrinsics). */
template <int NCH>
inline void fuseChunkFast256(const __m256i *lv, const uint8_t *sp, uint8_t *op, const int16_t *a0,
                             const int16_t *a1, const int16_t *d0, const int16_t *d1, __m256i vt) {
  const __m256i c64 = _mm256_set1_epi16(64), c2 = _mm256_set1_epi16(2);
  for (int k = 0; k < NCH; ++k) {
    const __m256i sv = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(sp + 32 * k));
    __m256i r[2];
    for (int h = 0; h < 2; ++h) {
      const int i = 32 * k + 16 * h;
      const __m256i L = _mm256_cvtepu8_epi16(h ? _mm256_extracti128_si256(lv[k], 1)
                                               : _mm256_castsi256_si128(lv[k]));
      const __m256i S =
          _mm256_cvtepu8_epi16(h ? _mm256_extracti128_si256(sv, 1) : _mm256_castsi256_si128(sv));
      const __m256i A0 = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(a0 + i));
      const __m256i A1 = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(a1 + i));
      const __m256i D0 = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(d0 + i));
      const __m256i D1 = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(d1 + i));
      const __m256i A = _mm256_add_epi16(
          A0, _mm256_mulhi_epi16(_mm256_slli_epi16(_mm256_sub_epi16(A1, A0), 1), vt));
      const __m256i D = _mm256_add_epi16(
          D0, _mm256_mulhi_epi16(_mm256_slli_epi16(_mm256_sub_epi16(D1, D0), 1), vt));
      const __m256i t = _mm256_srai_epi16(
          _mm256_add_epi16(_mm256_mullo_epi16(A, _mm256_sub_epi16(L, S)), c64), 7);
      r[h] =
          _mm256_add_epi16(_mm256_add_epi16(S, t), _mm256_srai_epi16(_mm256_add_epi16(D, c2), 2));
    }
    /* packus works per 128-bit lane: restore the byte order */
    const __m256i packed = _mm256_permute4x64_epi64(_mm256_packus_epi16(r[0], r[1]), 0xD8);
    _mm256_storeu_si256(reinterpret_cast<__m256i *>(op + 32 * k), packed);
  }
}
#endif

/* One output row between thumbnail rows 0 and 1 (vertical weight t / 256): A and D are
 * interpolated on the fly. Chunks of pixels whose colour bytes are all below the fade start
 * have guard 1 everywhere, so a = A and the maths is the same for every byte: it runs on the
 * interleaved bytes directly. Other chunks go per pixel. */
template <int NCH, int OFF>
void fuseRow(const uint8_t *l, const uint8_t *s, uint8_t *o, int w, const int16_t *AI0,
             const int16_t *AI1, const int16_t *DI0, const int16_t *DI1, int t, const int16_t *M,
             const int16_t *const *G, const GuardParams &gp) {
  int x = 0;
  const int t7 = t << 7;
  const uchar fade = static_cast<uchar>(iclamp(gp.g1 - gp.range, 0, 255));
#if CV_SIMD
  const cv::v_int16 vt = cv::vx_setall_s16(static_cast<short>(t7));
#if defined(SF_FUSION_AVX2)
  {
    alignas(32) uchar padmask32[32];
    for (int i = 0; i < 32; ++i)
      padmask32[i] = (NCH == 4 && (i & 3) == (OFF == 0 ? 3 : 0)) ? 0xFF : 0;
    const __m256i vpad = _mm256_load_si256(reinterpret_cast<const __m256i *>(padmask32));
    const __m256i vfade = _mm256_set1_epi8(static_cast<char>(fade));
    const __m256i vt256 = _mm256_set1_epi16(static_cast<short>(t7));
    for (; x + 32 <= w; x += 32) {
      const uint8_t *lp = l + NCH * x, *sp = s + NCH * x;
      __m256i lv[NCH];
      __m256i hi = _mm256_setzero_si256();
      for (int k = 0; k < NCH; ++k) {
        lv[k] = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(lp + 32 * k));
        hi = _mm256_max_epu8(hi, NCH == 4 ? _mm256_andnot_si256(vpad, lv[k]) : lv[k]);
      }
      const __m256i ge = _mm256_cmpeq_epi8(_mm256_max_epu8(hi, vfade), hi);
      if (_mm256_movemask_epi8(ge) != 0) {
        for (int h = 0; h < 32; h += VL) {
          const int xx = x + h, i = NCH * xx;
          const int16_t *Gx[3] = {G[0] + xx, G[1] + xx, G[2] + xx};
          fuseChunkSlowLerp<NCH, OFF>(l + i, s + i, o + i, AI0 + i, AI1 + i, DI0 + i, DI1 + i, vt,
                                      M + xx, Gx, gp);
        }
        continue;
      }
      const int i = NCH * x;
      fuseChunkFast256<NCH>(lv, sp, o + i, AI0 + i, AI1 + i, DI0 + i, DI1 + i, vt256);
    }
  }
#endif
  uchar padmask[VL];
  for (int i = 0; i < VL; ++i)
    padmask[i] = (NCH == 4 && (i & 3) == (OFF == 0 ? 3 : 0)) ? 0xFF : 0;
  const cv::v_uint8 vpad = cv::vx_load(padmask);
  const cv::v_uint8 vfade = cv::vx_setall_u8(fade);
  const cv::v_int16 c64 = cv::vx_setall_s16(64), c2 = cv::vx_setall_s16(2);
  for (; x + VL <= w; x += VL) {
    const uint8_t *lp = l + NCH * x, *sp = s + NCH * x;
    const int i0 = NCH * x;
    cv::v_uint8 lv[NCH];
    cv::v_uint8 hi = cv::vx_setzero_u8();
    for (int k = 0; k < NCH; ++k) {
      lv[k] = cv::vx_load(lp + VL * k);
      hi = cv::v_max(hi, NCH == 4 ? cv::v_select(vpad, cv::vx_setzero_u8(), lv[k]) : lv[k]);
    }
    if (cv::v_check_any(hi >= vfade)) {
      const int16_t *Gx[3] = {G[0] + x, G[1] + x, G[2] + x};
      fuseChunkSlowLerp<NCH, OFF>(lp, sp, o + i0, AI0 + i0, AI1 + i0, DI0 + i0, DI1 + i0, vt, M + x,
                                  Gx, gp);
      continue;
    }
    for (int k = 0; k < NCH; ++k) {
      cv::v_uint16 l_lo, l_hi, s_lo, s_hi;
      cv::v_expand(lv[k], l_lo, l_hi);
      cv::v_expand(cv::vx_load(sp + VL * k), s_lo, s_hi);
      const cv::v_int16 L0 = cv::v_reinterpret_as_s16(l_lo), L1 = cv::v_reinterpret_as_s16(l_hi);
      const cv::v_int16 S0 = cv::v_reinterpret_as_s16(s_lo), S1 = cv::v_reinterpret_as_s16(s_hi);
      const int j = i0 + VL * k;
      const cv::v_int16 A0 = lerpVec(AI0 + j, AI1 + j, vt),
                        A1 = lerpVec(AI0 + j + HL, AI1 + j + HL, vt);
      const cv::v_int16 D0 = lerpVec(DI0 + j, DI1 + j, vt),
                        D1 = lerpVec(DI0 + j + HL, DI1 + j + HL, vt);
      const cv::v_int16 r0 =
          S0 + cv::v_shr<7>(cv::v_mul_wrap(A0, L0 - S0) + c64) + cv::v_shr<2>(D0 + c2);
      const cv::v_int16 r1 =
          S1 + cv::v_shr<7>(cv::v_mul_wrap(A1, L1 - S1) + c64) + cv::v_shr<2>(D1 + c2);
      cv::v_store(o + NCH * x + VL * k, cv::v_pack_u(r0, r1));
    }
  }
#endif
  for (; x < w; ++x) {
    const int j = NCH * x + OFF;
    const int dd[3] = {lerpValue(DI0[j], DI1[j], t7), lerpValue(DI0[j + 1], DI1[j + 1], t7),
                       lerpValue(DI0[j + 2], DI1[j + 2], t7)};
    const int gg[3] = {G[0][x], G[1][x], G[2][x]};
    fusePixel<NCH, OFF>(l + NCH * x, s + NCH * x, o + NCH * x, lerpValue(AI0[j], AI1[j], t7), M[x],
                        dd, gg, gp);
  }
}

template <int NCH, int OFF>
void interleaveRow(const int16_t *A, const int16_t *const *D, int16_t *AI, int16_t *DI, int w) {
  const int pad = OFF == 0 ? 3 : 0;
  int x = 0;
#if CV_SIMD
  for (; x + HL <= w; x += HL) {
    const cv::v_uint16 a = cv::v_reinterpret_as_u16(cv::vx_load(A + x));
    const cv::v_uint16 d0 = cv::v_reinterpret_as_u16(cv::vx_load(D[0] + x));
    const cv::v_uint16 d1 = cv::v_reinterpret_as_u16(cv::vx_load(D[1] + x));
    const cv::v_uint16 d2 = cv::v_reinterpret_as_u16(cv::vx_load(D[2] + x));
    ushort *ai = reinterpret_cast<ushort *>(AI + NCH * x);
    ushort *di = reinterpret_cast<ushort *>(DI + NCH * x);
    if (NCH == 3) {
      cv::v_store_interleave(ai, a, a, a);
      cv::v_store_interleave(di, d0, d1, d2);
    } else {
      const cv::v_uint16 c128 = cv::vx_setall_u16(128), z = cv::vx_setzero_u16();
      if (OFF == 0) {
        cv::v_store_interleave(ai, a, a, a, c128);
        cv::v_store_interleave(di, d0, d1, d2, z);
      } else {
        cv::v_store_interleave(ai, c128, a, a, a);
        cv::v_store_interleave(di, z, d0, d1, d2);
      }
    }
  }
#endif
  for (; x < w; ++x) {
    for (int c = 0; c < 3; ++c) {
      AI[NCH * x + OFF + c] = A[x];
      DI[NCH * x + OFF + c] = D[c][x];
    }
    if (NCH == 4) {
      AI[NCH * x + pad] = 128;
      DI[NCH * x + pad] = 0;
    }
  }
}

void lerpRow(const int16_t *a, const int16_t *b, int t, int16_t *dst, int n) {
  int i = 0;
#if defined(SF_FUSION_AVX2)
  const __m256i vt256 = _mm256_set1_epi16(static_cast<short>(t << 7));
  for (; i + 16 <= n; i += 16) {
    const __m256i va = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(a + i));
    const __m256i vb = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(b + i));
    _mm256_storeu_si256(
        reinterpret_cast<__m256i *>(dst + i),
        _mm256_add_epi16(
            va, _mm256_mulhi_epi16(_mm256_slli_epi16(_mm256_sub_epi16(vb, va), 1), vt256)));
  }
#endif
#if CV_SIMD
  const cv::v_int16 vt = cv::vx_setall_s16(static_cast<short>(t << 7));
  for (; i + HL <= n; i += HL) {
    const cv::v_int16 va = cv::vx_load(a + i), vb = cv::vx_load(b + i);
    cv::v_store(dst + i, va + cv::v_mul_hi(cv::v_shl<1>(vb - va), vt));
  }
#endif
  for (; i < n; ++i)
    dst[i] = static_cast<int16_t>(a[i] + (((2 * (b[i] - a[i])) * (t << 7)) >> 16));
}

void accumulateRow(const uint8_t *src, uint16_t *acc, int n) {
  int i = 0;
#if defined(SF_FUSION_AVX2)
  for (; i + 32 <= n; i += 32) {
    const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(src + i));
    __m256i *p0 = reinterpret_cast<__m256i *>(acc + i),
            *p1 = reinterpret_cast<__m256i *>(acc + i + 16);
    _mm256_storeu_si256(p0, _mm256_add_epi16(_mm256_loadu_si256(p0),
                                             _mm256_cvtepu8_epi16(_mm256_castsi256_si128(v))));
    _mm256_storeu_si256(p1, _mm256_add_epi16(_mm256_loadu_si256(p1),
                                             _mm256_cvtepu8_epi16(_mm256_extracti128_si256(v, 1))));
  }
#endif
#if CV_SIMD
  for (; i + VL <= n; i += VL) {
    cv::v_uint16 lo, hi;
    cv::v_expand(cv::vx_load(src + i), lo, hi);
    cv::v_store(acc + i, cv::vx_load(acc + i) + lo);
    cv::v_store(acc + i + HL, cv::vx_load(acc + i + HL) + hi);
  }
#endif
  for (; i < n; ++i)
    acc[i] = static_cast<uint16_t>(acc[i] + src[i]);
}

} // namespace

extern const FusionKernels kKernels;
const FusionKernels kKernels = {
    {fuseRow<3, 0>, fuseRow<4, 0>, fuseRow<4, 1>},
    lerpRow,
    {interleaveRow<3, 0>, interleaveRow<4, 0>, interleaveRow<4, 1>},
    accumulateRow,
};

} // namespace SF_FUSION_NS
} // namespace hdr
} // namespace sf
