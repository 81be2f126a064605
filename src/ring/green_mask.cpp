#include "ring/green_mask.h"

#include "common/cpu_features.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <opencv2/imgproc.hpp>

#include <emmintrin.h> // SSE2: part of the x86-64 baseline, so no runtime dispatch is needed
#include <immintrin.h> // AVX2 for the sample gather: runtime dispatch (gather16)

namespace sf {
namespace ring {

GreenTest::GreenTest(const GreenThresholds &t) {
  const double lo = std::clamp(t.hue_min, 60.0, 180.0), hi = std::clamp(t.hue_max, 60.0, 180.0);
  hue_lo = static_cast<int>(std::ceil(lo - 120.0));
  hue_hi = static_cast<int>(std::floor(hi - 120.0));
  sat_num = static_cast<int>(std::lround(std::clamp(t.sat_min, 0.0, 1.0) * 256.0));
  val_min = static_cast<int>(std::ceil(std::clamp(t.val_min, 0.0, 255.0)));
  hl_val =
      t.highlight_val >= 255.0 ? 256 : static_cast<int>(std::ceil(std::max(0.0, t.highlight_val)));
  hl_sat_num = static_cast<int>(std::lround(std::clamp(t.highlight_sat, 0.0, 1.0) * 256.0));
  dark_margin4 = static_cast<int>(std::ceil(4.0 * std::clamp(t.dark_margin, 0.0, 255.0)));
  // Sums of green below 256 keep every product of the 16-bit SIMD form in range (greenDarkRun).
  dark_max4 = dark_margin4 > 0 ? 4 * std::min(val_min, 64) : 0;
}

namespace {

// YUV -> RGB in 10-bit fixed point: limited range (Y 16-235, chroma 16-240) or full range (0-255,
// JPEG / MJPEG), BT.601 or BT.709;
// coefficients x 1024, y0 the luma offset.
struct YuvMatrix {
  int ky, rv, gu, gv, bu, y0;
  YuvMatrix(bool bt709, bool full_range) {
    if (full_range) {
      ky = 1024, y0 = 0;
      rv = bt709 ? 1613 : 1436, gu = bt709 ? -192 : -352, gv = bt709 ? -479 : -731;
      bu = bt709 ? 1900 : 1815;
    } else {
      ky = 1192, y0 = 16;
      rv = bt709 ? 1836 : 1634, gu = bt709 ? -218 : -401, gv = bt709 ? -546 : -832;
      bu = bt709 ? 2163 : 2066;
    }
  }
  inline void rgb(int y, int u, int v, int &r, int &g, int &b) const {
    const int yy = ky * (y - y0) + 512;
    u -= 128;
    v -= 128;
    r = std::clamp((yy + rv * v) >> 10, 0, 255);
    g = std::clamp((yy + gu * u + gv * v) >> 10, 0, 255);
    b = std::clamp((yy + bu * u) >> 10, 0, 255);
  }
};

struct RgbOrder {
  int bpp, r, g, b;
};

RgbOrder rgbOrder(PixelLayout l) {
  switch (l) {
  case PixelLayout::RGB:
    return {3, 0, 1, 2};
  case PixelLayout::BGR:
    return {3, 2, 1, 0};
  case PixelLayout::RGBx:
    return {4, 0, 1, 2};
  case PixelLayout::BGRx:
    return {4, 2, 1, 0};
  case PixelLayout::xRGB:
    return {4, 1, 2, 3};
  case PixelLayout::xBGR:
    return {4, 3, 2, 1};
  default:
    return {0, 0, 0, 0};
  }
}

// The GreenTest on n pixels given as planes (r, g, b), 16 at a time in 16-bit lanes; out[i] is
// 255 or 0, bit-identical to the scalar test (tested on every 8-bit colour). Every product fits
// 16 bits: c * 256 and sat_num * g are <= 65280 (compared unsigned), 60 * (b - r) and
// hue * c are within +-15300 (signed).
void greenRun(const GreenTest &t, const std::uint8_t *r, const std::uint8_t *g,
              const std::uint8_t *b, int n, std::uint8_t *out) {
  int i = 0;
  const __m128i z = _mm_setzero_si128();
  const __m128i vmin = _mm_set1_epi16(static_cast<short>(t.val_min));
  const __m128i hlv = _mm_set1_epi16(static_cast<short>(t.hl_val));
  const __m128i satn = _mm_set1_epi16(static_cast<short>(t.sat_num));
  const __m128i hlsn = _mm_set1_epi16(static_cast<short>(t.hl_sat_num));
  const __m128i hlo = _mm_set1_epi16(static_cast<short>(t.hue_lo));
  const __m128i hhi = _mm_set1_epi16(static_cast<short>(t.hue_hi));
  const __m128i k60 = _mm_set1_epi16(60);
  auto half = [&](__m128i R, __m128i G, __m128i B) {
    // a >= b for unsigned 16-bit: b -sat a == 0.
    auto geu = [&](__m128i a, __m128i bb) { return _mm_cmpeq_epi16(_mm_subs_epu16(bb, a), z); };
    const __m128i bad = _mm_or_si128(_mm_or_si128(_mm_cmplt_epi16(G, R), _mm_cmplt_epi16(G, B)),
                                     _mm_cmplt_epi16(G, vmin));
    const __m128i mn = _mm_min_epi16(R, B);
    const __m128i c = _mm_sub_epi16(G, mn);
    const __m128i h = _mm_mullo_epi16(k60, _mm_sub_epi16(B, R));
    const __m128i c256 = _mm_slli_epi16(c, 8);
    const __m128i sat = geu(c256, _mm_mullo_epi16(satn, G));
    const __m128i loOk = _mm_xor_si128(_mm_cmplt_epi16(h, _mm_mullo_epi16(hlo, c)),
                                       _mm_cmpeq_epi16(z, z)); // h >= lo * c
    const __m128i hiOk = _mm_xor_si128(_mm_cmpgt_epi16(h, _mm_mullo_epi16(hhi, c)),
                                       _mm_cmpeq_epi16(z, z)); // h <= hi * c
    const __m128i hl60 = _mm_xor_si128(_mm_cmpgt_epi16(h, _mm_mullo_epi16(k60, c)),
                                       _mm_cmpeq_epi16(z, z)); // h <= 60 * c
    const __m128i hl =
        _mm_and_si128(_mm_and_si128(_mm_xor_si128(_mm_cmplt_epi16(G, hlv), _mm_cmpeq_epi16(z, z)),
                                    geu(c256, _mm_mullo_epi16(hlsn, G))),
                      hl60);
    const __m128i pass =
        _mm_and_si128(loOk, _mm_or_si128(_mm_and_si128(sat, hiOk), _mm_andnot_si128(sat, hl)));
    // c == 0 fails (then h == 0 and the hue limits could pass).
    return _mm_andnot_si128(_mm_or_si128(bad, _mm_cmpeq_epi16(c, z)), pass);
  };
  for (; i + 16 <= n; i += 16) {
    const __m128i R = _mm_loadu_si128(reinterpret_cast<const __m128i *>(r + i));
    const __m128i G = _mm_loadu_si128(reinterpret_cast<const __m128i *>(g + i));
    const __m128i B = _mm_loadu_si128(reinterpret_cast<const __m128i *>(b + i));
    const __m128i lo =
        half(_mm_unpacklo_epi8(R, z), _mm_unpacklo_epi8(G, z), _mm_unpacklo_epi8(B, z));
    const __m128i hi =
        half(_mm_unpackhi_epi8(R, z), _mm_unpackhi_epi8(G, z), _mm_unpackhi_epi8(B, z));
    _mm_storeu_si128(reinterpret_cast<__m128i *>(out + i), _mm_packs_epi16(lo, hi));
  }
  for (; i < n; ++i)
    out[i] = t(r[i], g[i], b[i]) ? 255 : 0;
}

// 16 samples (every step-th pixel from p) into the three planes: two 8-lane dword gathers of
// each sample's first 4 bytes (all inside the frame: the caller checks), the channel bytes
// picked per 128-bit lane and the lanes' dwords interleaved so that each plane is one 64-bit
// half of two registers.
template <int BPP, int R, int G, int B>
__attribute__((target("avx2"))) void gather16(const std::uint8_t *p, int step, std::uint8_t *pr,
                                              std::uint8_t *pg, std::uint8_t *pb) {
  const __m256i idx =
      _mm256_mullo_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), _mm256_set1_epi32(step * BPP));
  const __m256i pick = _mm256_setr_epi8(
      R, R + 4, R + 8, R + 12, G, G + 4, G + 8, G + 12, B, B + 4, B + 8, B + 12, -1, -1, -1, -1, R,
      R + 4, R + 8, R + 12, G, G + 4, G + 8, G + 12, B, B + 4, B + 8, B + 12, -1, -1, -1, -1);
  const __m256i order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
  // (No lambda: it would not inherit the target attribute.)
  const __m256i v0 = _mm256_i32gather_epi32(reinterpret_cast<const int *>(p), idx, 1);
  const __m256i v1 =
      _mm256_i32gather_epi32(reinterpret_cast<const int *>(p + 8 * step * BPP), idx, 1);
  const __m256i w0 = _mm256_permutevar8x32_epi32(_mm256_shuffle_epi8(v0, pick), order);
  const __m256i w1 = _mm256_permutevar8x32_epi32(_mm256_shuffle_epi8(v1, pick), order);
  const __m128i rg0 = _mm256_castsi256_si128(w0), rg1 = _mm256_castsi256_si128(w1); // r, then g
  const __m128i bx0 = _mm256_extracti128_si256(w0, 1), bx1 = _mm256_extracti128_si256(w1, 1);
  _mm_storeu_si128(reinterpret_cast<__m128i *>(pr), _mm_unpacklo_epi64(rg0, rg1));
  _mm_storeu_si128(reinterpret_cast<__m128i *>(pg), _mm_unpackhi_epi64(rg0, rg1));
  _mm_storeu_si128(reinterpret_cast<__m128i *>(pb), _mm_unpacklo_epi64(bx0, bx1));
}

// greenRun's test on 16 pixels in 16-bit lanes, 256-bit (the same operations as its SSE2 form).
struct GreenTest256 {
  __m256i vmin, hlv, satn, hlsn, hlo, hhi;
};

__attribute__((target("avx2"))) inline __m256i green16(const GreenTest256 &k, __m256i R, __m256i G,
                                                       __m256i B) {
  const __m256i z = _mm256_setzero_si256(), ones = _mm256_cmpeq_epi16(z, z);
  const __m256i k60 = _mm256_set1_epi16(60);
  const __m256i bad =
      _mm256_or_si256(_mm256_or_si256(_mm256_cmpgt_epi16(R, G), _mm256_cmpgt_epi16(B, G)),
                      _mm256_cmpgt_epi16(k.vmin, G));
  const __m256i c = _mm256_sub_epi16(G, _mm256_min_epi16(R, B));
  const __m256i h = _mm256_mullo_epi16(k60, _mm256_sub_epi16(B, R));
  const __m256i c256 = _mm256_slli_epi16(c, 8);
  // a >= b for unsigned 16-bit: b -sat a == 0.
  const __m256i sat = _mm256_cmpeq_epi16(_mm256_subs_epu16(_mm256_mullo_epi16(k.satn, G), c256), z);
  const __m256i loOk = _mm256_xor_si256(_mm256_cmpgt_epi16(_mm256_mullo_epi16(k.hlo, c), h), ones);
  const __m256i hiOk = _mm256_xor_si256(_mm256_cmpgt_epi16(h, _mm256_mullo_epi16(k.hhi, c)), ones);
  const __m256i hl60 = _mm256_xor_si256(_mm256_cmpgt_epi16(h, _mm256_mullo_epi16(k60, c)), ones);
  const __m256i hl = _mm256_and_si256(
      _mm256_and_si256(
          _mm256_xor_si256(_mm256_cmpgt_epi16(k.hlv, G), ones),
          _mm256_cmpeq_epi16(_mm256_subs_epu16(_mm256_mullo_epi16(k.hlsn, G), c256), z)),
      hl60);
  const __m256i pass = _mm256_and_si256(
      loOk, _mm256_or_si256(_mm256_and_si256(sat, hiOk), _mm256_andnot_si256(sat, hl)));
  return _mm256_andnot_si256(_mm256_or_si256(bad, _mm256_cmpeq_epi16(c, z)), pass);
}

// greenRun 32 pixels at a time (AVX2), the rest by greenRun.
__attribute__((target("avx2"))) void greenRunAvx2(const GreenTest &t, const std::uint8_t *r,
                                                  const std::uint8_t *g, const std::uint8_t *b,
                                                  int n, std::uint8_t *out) {
  GreenTest256 k;
  k.vmin = _mm256_set1_epi16(static_cast<short>(t.val_min));
  k.hlv = _mm256_set1_epi16(static_cast<short>(t.hl_val));
  k.satn = _mm256_set1_epi16(static_cast<short>(t.sat_num));
  k.hlsn = _mm256_set1_epi16(static_cast<short>(t.hl_sat_num));
  k.hlo = _mm256_set1_epi16(static_cast<short>(t.hue_lo));
  k.hhi = _mm256_set1_epi16(static_cast<short>(t.hue_hi));
  int i = 0;
  for (; i + 32 <= n; i += 32) {
    const __m128i *pr = reinterpret_cast<const __m128i *>(r + i);
    const __m128i *pg = reinterpret_cast<const __m128i *>(g + i);
    const __m128i *pb = reinterpret_cast<const __m128i *>(b + i);
    const __m256i lo = green16(k, _mm256_cvtepu8_epi16(_mm_loadu_si128(pr)),
                               _mm256_cvtepu8_epi16(_mm_loadu_si128(pg)),
                               _mm256_cvtepu8_epi16(_mm_loadu_si128(pb)));
    const __m256i hi = green16(k, _mm256_cvtepu8_epi16(_mm_loadu_si128(pr + 1)),
                               _mm256_cvtepu8_epi16(_mm_loadu_si128(pg + 1)),
                               _mm256_cvtepu8_epi16(_mm_loadu_si128(pb + 1)));
    // packs works per 128-bit lane: put the 64-bit quarters back in pixel order.
    _mm256_storeu_si256(reinterpret_cast<__m256i *>(out + i),
                        _mm256_permute4x64_epi64(_mm256_packs_epi16(lo, hi), 0xD8));
  }
  greenRun(t, r + i, g + i, b + i, n - i, out + i);
}

// The dark rule (GreenTest::dark) on n 2x2-block sums given as planes, 16 at a time in 16-bit
// lanes (SSE2); out[i] |= 255 where it passes, bit-identical to the scalar rule (tested). Sums of
// green at or above dark_max4 (<= 256) fail first, so where a block can pass every product fits
// 16 bits (c <= 255, |60 (b - r)| <= 15300); elsewhere the wrapped products are masked out.
} // namespace

void greenDarkRun(const GreenTest &t, const std::uint16_t *r, const std::uint16_t *g,
                  const std::uint16_t *b, int n, std::uint8_t *out) {
  int i = 0;
  const __m128i ones = _mm_set1_epi16(-1);
  const __m128i dmax = _mm_set1_epi16(static_cast<short>(t.dark_max4));
  const __m128i m4 = _mm_set1_epi16(static_cast<short>(t.dark_margin4));
  const __m128i hlo = _mm_set1_epi16(static_cast<short>(t.hue_lo));
  const __m128i hhi = _mm_set1_epi16(static_cast<short>(t.hue_hi));
  const __m128i k60 = _mm_set1_epi16(60);
  auto eight = [&](const std::uint16_t *pr, const std::uint16_t *pg, const std::uint16_t *pb) {
    const __m128i R = _mm_loadu_si128(reinterpret_cast<const __m128i *>(pr));
    const __m128i G = _mm_loadu_si128(reinterpret_cast<const __m128i *>(pg));
    const __m128i B = _mm_loadu_si128(reinterpret_cast<const __m128i *>(pb));
    const __m128i dark = _mm_cmplt_epi16(G, dmax);
    const __m128i margin =
        _mm_xor_si128(_mm_cmplt_epi16(_mm_sub_epi16(G, _mm_max_epi16(R, B)), m4), ones);
    const __m128i c = _mm_sub_epi16(G, _mm_min_epi16(R, B));
    const __m128i h = _mm_mullo_epi16(k60, _mm_sub_epi16(B, R));
    const __m128i loOk = _mm_xor_si128(_mm_cmplt_epi16(h, _mm_mullo_epi16(hlo, c)), ones);
    const __m128i hiOk = _mm_xor_si128(_mm_cmpgt_epi16(h, _mm_mullo_epi16(hhi, c)), ones);
    return _mm_and_si128(_mm_and_si128(dark, margin), _mm_and_si128(loOk, hiOk));
  };
  for (; i + 16 <= n; i += 16) {
    const __m128i lo = eight(r + i, g + i, b + i), hi = eight(r + i + 8, g + i + 8, b + i + 8);
    __m128i *o = reinterpret_cast<__m128i *>(out + i);
    _mm_storeu_si128(o, _mm_or_si128(_mm_loadu_si128(o), _mm_packs_epi16(lo, hi)));
  }
  for (; i < n; ++i)
    if (t.dark(r[i], g[i], b[i]))
      out[i] = 255;
}

namespace {

// m samples (every step-th pixel from p, pixel last at most: the frame's last column) into the
// three planes; AVX2 gathers where allowed (vec) and the 4 bytes read at each sample lie inside
// the row (rowEnd).
template <int BPP, int R, int G, int B>
void samplePlanes(const std::uint8_t *p, const std::uint8_t *last, const std::uint8_t *rowEnd,
                  int m, int step, bool vec, std::uint8_t *pr, std::uint8_t *pg, std::uint8_t *pb) {
  const size_t span = static_cast<size_t>(15) * step * BPP + 4;
  int i = 0;
  if (vec)
    for (; i + 16 <= m && p + span <= rowEnd; i += 16, p += 16 * step * BPP)
      gather16<BPP, R, G, B>(p, step, pr + i, pg + i, pb + i);
  for (; i < m; ++i, p += step * BPP) {
    const std::uint8_t *q = p > last ? last : p;
    pr[i] = q[R];
    pg[i] = q[G];
    pb[i] = q[B];
  }
}

// The dark rule's 2x2 block sums of m samples (step px apart) read straight from the rows: p is
// the first sample in row y, p1 the same column in row y1 (the sample's row in the last one),
// last / last1 the rows' last pixels (a sample there is its own right neighbour). Each block's
// four pixels are adjacent in memory, so no gathers; the same integer sums as the sampled planes.
template <int BPP, int R, int G, int B>
void blockSumsFromRows(const std::uint8_t *p, const std::uint8_t *p1, const std::uint8_t *last,
                       const std::uint8_t *last1, int m, int step, std::uint16_t *sr,
                       std::uint16_t *sg, std::uint16_t *sb) {
  const size_t st = static_cast<size_t>(step) * BPP;
  // Samples whose right neighbour lies in the row: all but possibly the last one.
  const std::ptrdiff_t room = last - p - BPP; // bytes from the first right neighbour to last
  const int inside = room < 0 ? 0
                              : static_cast<int>(std::min<std::ptrdiff_t>(
                                    m, room / static_cast<std::ptrdiff_t>(st) + 1));
  int i = 0;
  if (step == 2 && inside > 0) {
    // The samples' blocks tile the two rows: the column sums first (16 bytes at a time, SSE2),
    // then each block adds its two columns.
    constexpr int kMaxBytes = 2 * 256 * 4; // maskRgb's chunk of 256 samples
    alignas(16) std::uint16_t col[kMaxBytes + 16];
    const int bytes = std::min(inside * 2 * BPP, kMaxBytes);
    int k = 0;
    const __m128i zero = _mm_setzero_si128();
    for (; k + 16 <= bytes; k += 16) {
      const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i *>(p + k));
      const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i *>(p1 + k));
      _mm_store_si128(reinterpret_cast<__m128i *>(col + k),
                      _mm_add_epi16(_mm_unpacklo_epi8(a, zero), _mm_unpacklo_epi8(b, zero)));
      _mm_store_si128(reinterpret_cast<__m128i *>(col + k + 8),
                      _mm_add_epi16(_mm_unpackhi_epi8(a, zero), _mm_unpackhi_epi8(b, zero)));
    }
    for (; k < bytes; ++k)
      col[k] = static_cast<std::uint16_t>(p[k] + p1[k]);
    const int n = bytes / (2 * BPP);
    for (; i < n; ++i) {
      const std::uint16_t *c = col + 2 * BPP * i;
      sr[i] = static_cast<std::uint16_t>(c[R] + c[BPP + R]);
      sg[i] = static_cast<std::uint16_t>(c[G] + c[BPP + G]);
      sb[i] = static_cast<std::uint16_t>(c[B] + c[BPP + B]);
    }
    p += n * st;
    p1 += n * st;
  }
  for (; i < inside; ++i, p += st, p1 += st) {
    sr[i] = static_cast<std::uint16_t>(p[R] + p[BPP + R] + p1[R] + p1[BPP + R]);
    sg[i] = static_cast<std::uint16_t>(p[G] + p[BPP + G] + p1[G] + p1[BPP + G]);
    sb[i] = static_cast<std::uint16_t>(p[B] + p[BPP + B] + p1[B] + p1[BPP + B]);
  }
  for (int i = inside; i < m; ++i, p += st, p1 += st) {
    const std::uint8_t *q = p + BPP > last ? last : p + BPP;
    const std::uint8_t *q1 = p1 + BPP > last1 ? last1 : p1 + BPP;
    sr[i] = static_cast<std::uint16_t>(p[R] + q[R] + p1[R] + q1[R]);
    sg[i] = static_cast<std::uint16_t>(p[G] + q[G] + p1[G] + q1[G]);
    sb[i] = static_cast<std::uint16_t>(p[B] + q[B] + p1[B] + q1[B]);
  }
}

template <int BPP, int R, int G, int B>
void maskRgb(const ImageView &img, const GreenTest &test, const cv::Rect &roi, int step,
             cv::Mat &mask, bool simd) {
  // Sampled pixels are copied into planes in chunks (on the stack), then tested 16 at a time.
  constexpr int kChunk = 256;
  alignas(16) std::uint8_t pr[kChunk], pg[kChunk], pb[kChunk];
  alignas(16) std::uint8_t qr[kChunk], qg[kChunk], qb[kChunk];
  alignas(16) std::uint16_t sr[kChunk], sg[kChunk], sb[kChunk];
  const bool vec = simd && cpuHasAvx2();
  const bool dark = test.dark_max4 > 0;
  auto rowAt = [&](int y) { return img.plane[0] + static_cast<size_t>(y) * img.stride[0]; };
  for (int j = 0; j < mask.rows; ++j) {
    const int y = roi.y + j * step, y1 = std::min(y + 1, img.height - 1);
    const std::uint8_t *row = rowAt(y) + roi.x * BPP;
    const std::uint8_t *rowEnd = rowAt(y) + static_cast<size_t>(img.width) * BPP;
    const std::uint8_t *row1 = rowAt(y1) + roi.x * BPP;
    const std::uint8_t *rowEnd1 = rowAt(y1) + static_cast<size_t>(img.width) * BPP;
    std::uint8_t *out = mask.ptr<std::uint8_t>(j);
    for (int i0 = 0; i0 < mask.cols; i0 += kChunk) {
      const int m = std::min(kChunk, mask.cols - i0);
      const size_t off = static_cast<size_t>(i0) * step * BPP;
      samplePlanes<BPP, R, G, B>(row + off, rowEnd - BPP, rowEnd, m, step, vec, pr, pg, pb);
      if (vec)
        greenRunAvx2(test, pr, pg, pb, m, out + i0);
      else
        greenRun(test, pr, pg, pb, m, out + i0);
      if (!dark)
        continue;
      // 2x2 block sums: the sample, its right neighbour (the sample itself in the last column),
      // the row below (the same row in the last one) and its right neighbour.
      if (simd) { // read straight from the two rows (integer sums: the same values)
        blockSumsFromRows<BPP, R, G, B>(row + off, row1 + off, rowEnd - BPP, rowEnd1 - BPP, m, step,
                                        sr, sg, sb);
        greenDarkRun(test, sr, sg, sb, m, out + i0);
        continue;
      }
      for (int i = 0; i < m; ++i) {
        sr[i] = pr[i];
        sg[i] = pg[i];
        sb[i] = pb[i];
      }
      const std::uint8_t *starts[3] = {row + off + BPP, row1 + off, row1 + off + BPP};
      const std::uint8_t *lasts[3] = {rowEnd - BPP, rowEnd1 - BPP, rowEnd1 - BPP};
      const std::uint8_t *ends[3] = {rowEnd, rowEnd1, rowEnd1};
      for (int k = 0; k < 3; ++k) {
        samplePlanes<BPP, R, G, B>(starts[k], lasts[k], ends[k], m, step, vec, qr, qg, qb);
        for (int i = 0; i < m; ++i) {
          sr[i] = static_cast<std::uint16_t>(sr[i] + qr[i]);
          sg[i] = static_cast<std::uint16_t>(sg[i] + qg[i]);
          sb[i] = static_cast<std::uint16_t>(sb[i] + qb[i]);
        }
      }
      greenDarkRun(test, sr, sg, sb, m, out + i0);
    }
  }
}

// Chroma of luma sample (x, y), nearest sample.
inline void chromaNearest(const ImageView &img, int x, int y, int &yv, int &u, int &v) {
  switch (img.layout) {
  case PixelLayout::UYVY: {
    const std::uint8_t *p = img.plane[0] + static_cast<size_t>(y) * img.stride[0] + (x & ~1) * 2;
    u = p[0];
    v = p[2];
    yv = p[(x & 1) ? 3 : 1];
    return;
  }
  case PixelLayout::YUY2: {
    const std::uint8_t *p = img.plane[0] + static_cast<size_t>(y) * img.stride[0] + (x & ~1) * 2;
    u = p[1];
    v = p[3];
    yv = p[(x & 1) ? 2 : 0];
    return;
  }
  case PixelLayout::I420:
    yv = img.plane[0][static_cast<size_t>(y) * img.stride[0] + x];
    u = img.plane[1][static_cast<size_t>(y >> 1) * img.stride[1] + (x >> 1)];
    v = img.plane[2][static_cast<size_t>(y >> 1) * img.stride[2] + (x >> 1)];
    return;
  case PixelLayout::NV12: {
    yv = img.plane[0][static_cast<size_t>(y) * img.stride[0] + x];
    const std::uint8_t *uv = img.plane[1] + static_cast<size_t>(y >> 1) * img.stride[1] + (x & ~1);
    u = uv[0];
    v = uv[1];
    return;
  }
  default:
    yv = u = v = 128;
  }
}

// Where a YUV layout keeps a row's samples: luma and chroma as byte offset + element stride
// from a row start, so that the per-pixel loops need no layout switch.
struct YuvRows {
  const std::uint8_t *y_plane, *u_plane, *v_plane;
  int y_stride, c_stride_u, c_stride_v;
  int y_off, y_es;       // luma byte of pixel x: y_off + x * y_es
  int u_off, v_off, ces; // chroma of chroma column c: u_off / v_off + c * ces
  bool v_sub;            // chroma rows at half vertical resolution (4:2:0)
  bool packed = false;   // 4:2:2 in one plane: a 4-byte macropixel per two luma columns
  explicit YuvRows(const ImageView &img) {
    y_plane = img.plane[0];
    y_stride = img.stride[0];
    switch (img.layout) {
    case PixelLayout::UYVY:
    case PixelLayout::YUY2: {
      const bool uyvy = img.layout == PixelLayout::UYVY;
      u_plane = v_plane = img.plane[0];
      c_stride_u = c_stride_v = img.stride[0];
      y_off = uyvy ? 1 : 0;
      y_es = 2;
      u_off = uyvy ? 0 : 1;
      v_off = uyvy ? 2 : 3;
      ces = 4;
      v_sub = false;
      packed = true;
      return;
    }
    case PixelLayout::NV12:
      u_plane = v_plane = img.plane[1];
      c_stride_u = c_stride_v = img.stride[1];
      y_off = 0;
      y_es = 1;
      u_off = 0;
      v_off = 1;
      ces = 2;
      v_sub = true;
      return;
    default: // I420
      u_plane = img.plane[1];
      v_plane = img.plane[2];
      c_stride_u = img.stride[1];
      c_stride_v = img.stride[2];
      y_off = 0;
      y_es = 1;
      u_off = v_off = 0;
      ces = 1;
      v_sub = true;
      return;
    }
  }
  const std::uint8_t *lumaRow(int y) const {
    return y_plane + static_cast<size_t>(y) * y_stride + y_off;
  }
  const std::uint8_t *uRow(int cy) const {
    return u_plane + static_cast<size_t>(cy) * c_stride_u + u_off;
  }
  const std::uint8_t *vRow(int cy) const {
    return v_plane + static_cast<size_t>(cy) * c_stride_v + v_off;
  }
};

// YuvMatrix::rgb on 8 samples in SSE2 (part of the x86-64 baseline), given as 16-bit Y - y0,
// U - 128 and V - 128: _mm_madd_epi16 forms the same 32-bit sums, the arithmetic shift and the
// saturating packs give its >> 10 and clamp, so the bytes are bit-identical (test_green_mask).
struct YuvToRgb8 {
  __m128i kY, kR, kG, kB, one, y0;
  explicit YuvToRgb8(const YuvMatrix &m) {
    // Coefficient pairs as 32-bit lanes (low 16 bits: the first factor's coefficient).
    auto pair = [](int lo, int hi) {
      return _mm_set1_epi32(static_cast<int>((static_cast<unsigned>(hi) << 16) |
                                             (static_cast<unsigned>(lo) & 0xffffu)));
    };
    kY = pair(m.ky, 512); // (Y - y0, 1) . (ky, 512)
    kR = pair(0, m.rv);   // (U - 128, V - 128) . (0, rv)
    kG = pair(m.gu, m.gv);
    kB = pair(m.bu, 0);
    one = _mm_set1_epi16(1);
    y0 = _mm_set1_epi16(static_cast<short>(m.y0));
  }
  inline void operator()(__m128i Y, __m128i U, __m128i V, std::uint8_t *r, std::uint8_t *g,
                         std::uint8_t *b) const {
    __m128i out[3][2];
    for (int h = 0; h < 2; ++h) {
      const __m128i y1 = h ? _mm_unpackhi_epi16(Y, one) : _mm_unpacklo_epi16(Y, one);
      const __m128i uv = h ? _mm_unpackhi_epi16(U, V) : _mm_unpacklo_epi16(U, V);
      const __m128i yy = _mm_madd_epi16(y1, kY);
      out[0][h] = _mm_srai_epi32(_mm_add_epi32(yy, _mm_madd_epi16(uv, kR)), 10);
      out[1][h] = _mm_srai_epi32(_mm_add_epi32(yy, _mm_madd_epi16(uv, kG)), 10);
      out[2][h] = _mm_srai_epi32(_mm_add_epi32(yy, _mm_madd_epi16(uv, kB)), 10);
    }
    std::uint8_t *dst[3] = {r, g, b};
    for (int q = 0; q < 3; ++q) {
      const __m128i w = _mm_packs_epi32(out[q][0], out[q][1]); // |value| < 2^15: exact
      _mm_storel_epi64(reinterpret_cast<__m128i *>(dst[q]), _mm_packus_epi16(w, w));
    }
  }
};

// Samples per call of the YUV row kernels (maskYuv's chunk).
constexpr int kYuvChunk = 256;

// n (<= kYuvChunk) samples of luma row y at x = min(x0 + i * step, x_max), nearest chroma (as
// chromaNearest), converted with m into the three planes (YuvToRgb8, 8 at a time).
void yuvSamplesRgb(const YuvRows &rows, const YuvMatrix &m, int y, int x0, int step, int x_max,
                   int n, std::uint8_t *pr, std::uint8_t *pg, std::uint8_t *pb) {
  alignas(16) std::uint8_t gy[kYuvChunk], gu[kYuvChunk], gv[kYuvChunk];
  const std::uint8_t *ly = rows.lumaRow(y);
  const int cy = rows.v_sub ? y >> 1 : y;
  const std::uint8_t *row_u = rows.uRow(cy), *row_v = rows.vRow(cy);
  // Gather the samples' bytes. With an even step the chroma column advances by step / 2 per
  // sample, so pointers walk the row; samples past the last column repeat it.
  int i = 0;
  if (step % 2 == 0 && x0 <= x_max) {
    const int safe = std::min(n, (x_max - x0) / step + 1);
    const std::uint8_t *py = ly + static_cast<size_t>(x0) * rows.y_es;
    const size_t c0 = static_cast<size_t>(x0 >> 1) * rows.ces;
    const std::uint8_t *pu = row_u + c0, *pv = row_v + c0;
    const size_t sy = static_cast<size_t>(step) * rows.y_es,
                 sc = static_cast<size_t>(step / 2) * rows.ces;
    for (; i < safe; ++i, py += sy, pu += sc, pv += sc) {
      gy[i] = *py;
      gu[i] = *pu;
      gv[i] = *pv;
    }
  }
  for (; i < n; ++i) {
    const int x = std::min(x0 + i * step, x_max);
    const int c = (x >> 1) * rows.ces;
    gy[i] = ly[x * rows.y_es];
    gu[i] = row_u[c];
    gv[i] = row_v[c];
  }
  const YuvToRgb8 conv(m);
  i = 0;
  const __m128i z = _mm_setzero_si128();
  const __m128i k128 = _mm_set1_epi16(128);
  for (; i + 8 <= n; i += 8) {
    const __m128i Y = _mm_sub_epi16(
        _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i *>(gy + i)), z), conv.y0);
    const __m128i U = _mm_sub_epi16(
        _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i *>(gu + i)), z), k128);
    const __m128i V = _mm_sub_epi16(
        _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i *>(gv + i)), z), k128);
    conv(Y, U, V, pr + i, pg + i, pb + i);
  }
  for (; i < n; ++i) {
    int r, g, b;
    m.rgb(gy[i], gu[i], gv[i], r, g, b);
    pr[i] = static_cast<std::uint8_t>(r);
    pg[i] = static_cast<std::uint8_t>(g);
    pb[i] = static_cast<std::uint8_t>(b);
  }
}

// Packed 4:2:2 (UYVY, YUY2) sampled at an even step <= 4 from an even x0: sample x's
// macropixel holds its luma, its right neighbour's (x + 1) and their shared chroma, so one load
// gives both. Fills p (at x) and, unless q is null, q (at x + 1) for the first samples, in groups
// of 8, whose x + 1 lies in the row (and, at step 4, whose 16-byte loads do); returns how many.
int packedPairRgb(const YuvRows &rows, const YuvToRgb8 &conv, int y, int x0, int step, int width,
                  int n, std::uint8_t *const p[3], std::uint8_t *const q[3]) {
  const int k = step / 2; // macropixels per sample
  const int cw = (width + 1) / 2;
  // Sample i is macropixel x0 / 2 + k i; x + 1 <= width - 1, and at step 4 the group's last
  // load reaches one macropixel further.
  auto count = [](int span, int per) { return span >= 0 ? span / per + 1 : 0; };
  int safe = std::min(n, count(width - 2 - x0, step));
  if (k == 2)
    safe = std::min(safe, count(cw - 2 - x0 / 2, 2));
  const std::uint8_t *base =
      rows.y_plane + static_cast<size_t>(y) * rows.y_stride + static_cast<size_t>(x0 / 2) * 4;
  const int y0_off = rows.y_off, y1_off = rows.y_off + 2, u_off = rows.u_off, v_off = rows.v_off;
  const __m128i sY0 = _mm_cvtsi32_si128(8 * y0_off), sY1 = _mm_cvtsi32_si128(8 * y1_off);
  const __m128i sU = _mm_cvtsi32_si128(8 * u_off), sV = _mm_cvtsi32_si128(8 * v_off);
  const __m128i ff = _mm_set1_epi32(0xff);
  const __m128i k128 = _mm_set1_epi16(128);
  auto field = [&](__m128i a, __m128i b, __m128i sh) {
    return _mm_packs_epi32(_mm_and_si128(_mm_srl_epi32(a, sh), ff),
                           _mm_and_si128(_mm_srl_epi32(b, sh), ff));
  };
  int i = 0;
  for (; i + 8 <= safe; i += 8) {
    const std::uint8_t *g = base + static_cast<size_t>(i) * k * 4;
    __m128i a, b;
    if (k == 1) {
      a = _mm_loadu_si128(reinterpret_cast<const __m128i *>(g));
      b = _mm_loadu_si128(reinterpret_cast<const __m128i *>(g + 16));
    } else { // every other macropixel: lanes 0 and 2 of each load
      auto even = [](const std::uint8_t *s0, const std::uint8_t *s1) {
        const __m128i v0 = _mm_shuffle_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i *>(s0)),
                                             _MM_SHUFFLE(3, 1, 2, 0));
        const __m128i v1 = _mm_shuffle_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i *>(s1)),
                                             _MM_SHUFFLE(3, 1, 2, 0));
        return _mm_unpacklo_epi64(v0, v1);
      };
      a = even(g, g + 16);
      b = even(g + 32, g + 48);
    }
    const __m128i U = _mm_sub_epi16(field(a, b, sU), k128);
    const __m128i V = _mm_sub_epi16(field(a, b, sV), k128);
    conv(_mm_sub_epi16(field(a, b, sY0), conv.y0), U, V, p[0] + i, p[1] + i, p[2] + i);
    if (q)
      conv(_mm_sub_epi16(field(a, b, sY1), conv.y0), U, V, q[0] + i, q[1] + i, q[2] + i);
  }
  return i;
}

// The mask of a YUV view: each sampled pixel converted to RGB (YuvMatrix, nearest chroma) into
// planes, then the same SIMD tests as maskRgb (the colour test, and the dark rule on the 2x2
// block sums). The same mask as testing each pixel's pixelRgb colour (test_green_mask).
void maskYuv(const ImageView &img, const GreenTest &test, const cv::Rect &roi, int step,
             cv::Mat &mask, bool simd) {
  constexpr int kChunk = kYuvChunk;
  // Planes of the samples (x, y), (x + 1, y), (x, y1), (x + 1, y1).
  alignas(16) std::uint8_t planes[4][3][kChunk];
  alignas(16) std::uint16_t sr[kChunk], sg[kChunk], sb[kChunk];
  const bool vec = simd && cpuHasAvx2();
  const bool dark = test.dark_max4 > 0;
  const YuvMatrix m(img.bt709, img.full_range);
  const YuvToRgb8 conv(m);
  const YuvRows rows(img);
  const int x_max = img.width - 1;
  const bool pairs = simd && rows.packed && (step == 2 || step == 4) && roi.x % 2 == 0;
  // Row yy's samples at x (into P) and, with right, at x + 1 (into Q).
  auto rowPlanes = [&](int yy, int x0, int n, int P, int Q, bool right) {
    std::uint8_t *p[3] = {planes[P][0], planes[P][1], planes[P][2]};
    std::uint8_t *q[3] = {planes[Q][0], planes[Q][1], planes[Q][2]};
    int done =
        pairs ? packedPairRgb(rows, conv, yy, x0, step, img.width, n, p, right ? q : nullptr) : 0;
    if (done < n) {
      yuvSamplesRgb(rows, m, yy, x0 + done * step, step, x_max, n - done, p[0] + done, p[1] + done,
                    p[2] + done);
      if (right)
        yuvSamplesRgb(rows, m, yy, x0 + done * step + 1, step, x_max, n - done, q[0] + done,
                      q[1] + done, q[2] + done);
    }
  };
  for (int j = 0; j < mask.rows; ++j) {
    const int y = roi.y + j * step, y1 = std::min(y + 1, img.height - 1);
    std::uint8_t *out = mask.ptr<std::uint8_t>(j);
    for (int i0 = 0; i0 < mask.cols; i0 += kChunk) {
      const int n = std::min(kChunk, mask.cols - i0);
      const int x0 = roi.x + i0 * step;
      rowPlanes(y, x0, n, 0, 1, dark);
      if (vec)
        greenRunAvx2(test, planes[0][0], planes[0][1], planes[0][2], n, out + i0);
      else
        greenRun(test, planes[0][0], planes[0][1], planes[0][2], n, out + i0);
      if (!dark)
        continue;
      rowPlanes(y1, x0, n, 2, 3, true);
      for (int i = 0; i < n; ++i) {
        sr[i] = static_cast<std::uint16_t>(planes[0][0][i] + planes[1][0][i] + planes[2][0][i] +
                                           planes[3][0][i]);
        sg[i] = static_cast<std::uint16_t>(planes[0][1][i] + planes[1][1][i] + planes[2][1][i] +
                                           planes[3][1][i]);
        sb[i] = static_cast<std::uint16_t>(planes[0][2][i] + planes[1][2][i] + planes[2][2][i] +
                                           planes[3][2][i]);
      }
      greenDarkRun(test, sr, sg, sb, n, out + i0);
    }
  }
}

// Smallest luma step (8-bit DN) across an odd 4:2:2 pixel that places its chroma (greennessYuv):
// ~5x the noise of a difference of two luma samples at the benchmark's 2 DN sensor noise. Chosen
// on the benchmark's arm scenes in UYVY over five RANSAC seeds from 4, 8, 16 and 32 DN and two
// noise-weighted blends (docs/ringdetect.md, thirteenth session).
constexpr int kGuideMinStep = 8;

// 4:2:0 chroma from luma (greennessYuv): the regression's denominator is the four chroma sites'
// sum of squared luma deviations plus this (DN^2), so that where their luma hardly differs (no
// edge: 4 DN RMS per site or less) the chroma stays near the bilinear value. Chosen on the
// benchmark's arm scenes in NV12 over five RANSAC seeds from 16, 64, 256 and 1024
// (docs/ringdetect.md, fourteenth session).
constexpr double kChromaFromLumaEps = 64.0;

// Luma averaged over chroma site (c, r) as the converter is modelled to have filtered the chroma
// there: horizontally [1 2 1] / 4 around luma column 2c when the chroma is co-sited, the mean of
// columns 2c and 2c + 1 when it is centred; 4:2:0 vertically the mean of rows 2r and 2r + 1
// (centred) or [1 2 1] / 4 around row 2r (co-sited); 4:2:2 row r itself. Clamped at the frame.
double siteLuma(const YuvRows &rows, const ImageView &img, int c, int r) {
  const int W = img.width, H = img.height, es = rows.y_es;
  // MPEG-2, the usual case, written out: through the general lambda below (not inlined) the
  // 24-frame NV12 profile took 1031.9 M instructions against 1018.0 M.
  if (rows.v_sub && img.chroma_h_cosited && !img.chroma_v_cosited) {
    const int xl = std::max(0, 2 * c - 1), xm = std::min(2 * c, W - 1),
              xr = std::min(2 * c + 1, W - 1);
    double acc = 0;
    for (int k = 0; k < 2; ++k) {
      const std::uint8_t *l = rows.lumaRow(std::min(2 * r + k, H - 1));
      acc += 0.25 * l[xl * es] + 0.5 * l[xm * es] + 0.25 * l[xr * es];
    }
    return 0.5 * acc;
  }
  auto row = [&](int y) {
    const std::uint8_t *l = rows.lumaRow(y);
    if (img.chroma_h_cosited)
      return 0.25 * l[std::max(0, 2 * c - 1) * es] + 0.5 * l[std::min(2 * c, W - 1) * es] +
             0.25 * l[std::min(2 * c + 1, W - 1) * es];
    return 0.5 * l[std::min(2 * c, W - 1) * es] + 0.5 * l[std::min(2 * c + 1, W - 1) * es];
  };
  if (!rows.v_sub)
    return row(r);
  if (img.chroma_v_cosited)
    return 0.25 * row(std::max(0, 2 * r - 1)) + 0.5 * row(std::min(2 * r, H - 1)) +
           0.25 * row(std::min(2 * r + 1, H - 1));
  return 0.5 * row(std::min(2 * r, H - 1)) + 0.5 * row(std::min(2 * r + 1, H - 1));
}

// Greenness (and, with edge, greenness + luma_weight x darkness) of a YUV view over roi: the
// chroma bilinearly interpolated at each luma sample (sited as the view says), clamped at the
// chroma plane's borders; in co-sited packed 4:2:2 the odd columns' chroma placed by the luma
// step instead, in 4:2:0 and in centred 4:2:2 every pixel's chroma corrected by its luma
// (below). One pass computes the chroma once for both images, row pointers instead of a
// layout switch per sample.
void greennessYuv(const ImageView &img, const cv::Rect &roi, double luma_weight, cv::Mat &green,
                  cv::Mat *edge) {
  // 2G - R - B of the YUV -> RGB matrix: the luma terms cancel, only chroma is left.
  double ku, kv;
  if (img.full_range) {
    ku = img.bt709 ? -(2 * 0.187324 + 1.8556) : -(2 * 0.344136 + 1.772);
    kv = img.bt709 ? -(2 * 0.468124 + 1.5748) : -(2 * 0.714136 + 1.402);
  } else {
    ku = img.bt709 ? -(2 * 0.2132 + 2.1124) : -(2 * 0.3918 + 2.0172);
    kv = img.bt709 ? -(2 * 0.5329 + 1.7927) : -(2 * 0.8130 + 1.5960);
  }
  // (R + G + B) / 3 of YuvMatrix (its range), with the chroma sampled as greenness samples
  // it, so that the two terms see the same chroma.
  const YuvMatrix m(img.bt709, img.full_range);
  const double my = m.ky / 1024.0, mu = (m.gu + m.bu) / (3 * 1024.0),
               mv = (m.rv + m.gv) / (3 * 1024.0);
  if (roi.width <= 0 || roi.height <= 0)
    return;
  const YuvRows rows(img);
  const int cw = (img.width + 1) / 2, ch = rows.v_sub ? (img.height + 1) / 2 : img.height;
  // Chroma coordinates of luma column x and row y (in chroma samples).
  const bool hc = img.chroma_h_cosited;
  const double x_shift = hc ? 0.0 : -0.25,
               y_shift = !rows.v_sub ? 0.0 : (img.chroma_v_cosited ? 0.0 : -0.25);
  const double y_scale = rows.v_sub ? 0.5 : 1.0;
  // The chroma from luma model (4:2:0, and 4:2:2 with centred chroma, where the luma step guide
  // below does not apply): the footprint luma of every chroma site the roi's pixels read
  // (siteLuma), once each.
  static thread_local std::vector<double> sites;
  int c_lo = 0, c_n = 0, r_lo = 0;
  const bool from_luma = img.chroma_from_luma && (rows.v_sub || !hc);
  if (from_luma) {
    c_lo = std::clamp(roi.x / 2 - (hc ? 0 : 1), 0, cw - 1);
    c_n = std::min(cw - 1, (roi.x + roi.width - 1) / 2 + 1) - c_lo + 1;
    int r_n;
    if (rows.v_sub) {
      r_lo = std::clamp((roi.y - 1) / 2, 0, ch - 1);
      r_n = std::min(ch - 1, (roi.y + roi.height) / 2 + 1) - r_lo + 1;
    } else {
      r_lo = roi.y;
      r_n = roi.height;
    }
    sites.resize(static_cast<size_t>(c_n) * r_n);
    for (int r = 0; r < r_n; ++r)
      for (int c = 0; c < c_n; ++c)
        sites[static_cast<size_t>(r) * c_n + c] = siteLuma(rows, img, c_lo + c, r_lo + r);
  }
  auto siteRow = [&](int r) { return &sites[static_cast<size_t>(r - r_lo) * c_n]; };
  static thread_local std::vector<double> slope_u, slope_v, col_u, col_v, col_y;
  for (auto *b : {&slope_u, &slope_v, &col_u, &col_v, &col_y})
    b->resize(c_n);
  int slope_y0 = -1, slope_y1 = -1;
  for (int j = 0; j < roi.height; ++j) {
    const int y = roi.y + j;
    const double fy = std::clamp(y * y_scale + y_shift, 0.0, double(ch - 1));
    const int y0 = static_cast<int>(fy);
    const double ay = fy - y0;
    // The row below only where it has weight (never in 4:2:2, whose chroma rows are the luma's).
    const int y1 = ay == 0 ? y0 : std::min(y0 + 1, ch - 1);
    const std::uint8_t *u0 = rows.uRow(y0), *u1 = rows.uRow(y1);
    const std::uint8_t *v0 = rows.vRow(y0), *v1 = rows.vRow(y1);
    const std::uint8_t *ly = rows.lumaRow(y);
    float *qg = green.ptr<float>(j);
    float *qe = edge ? edge->ptr<float>(j) : nullptr;
    const double wa = 1 - ay;
    auto store = [&](int i, double u, double v) {
      const float g = static_cast<float>(ku * (u - 128.0) + kv * (v - 128.0));
      qg[i] = g;
      if (qe) {
        const double mean =
            my * (ly[(roi.x + i) * rows.y_es] - m.y0) + mu * (u - 128) + mv * (v - 128);
        qe[i] = g + static_cast<float>(luma_weight * (255.0 - mean));
      }
    };
    if (from_luma) {
      // 4:2:0: a pixel's four chroma sites each hold the mean colour over their footprint, and
      // near an edge between two colours both chroma and luma are the same mix of the two: the
      // chroma is an affine function of the luma there. Its slope, fitted over the four sites
      // (their chroma against their footprint's luma, siteLuma), carries the bilinear chroma
      // from the sites' interpolated luma to the pixel's own: chroma = bilinear(C) + beta (Y -
      // bilinear(Ybar)). Regularised by kChromaFromLumaEps, so flat regions keep the bilinear
      // value. Why by hand: OpenCV's and GStreamer's conversions upsample chroma without the luma.
      const double *yb0 = siteRow(y0), *yb1 = siteRow(y1);
      // The slopes of chroma cell x0 (sites x0, x0 + 1 of chroma rows y0, y1), shared by the two
      // pixels of the cell in a row and by the two rows that read the same chroma rows.
      if (slope_y0 != y0 || slope_y1 != y1) {
        slope_y0 = y0;
        slope_y1 = y1;
        for (int c = 0; c < c_n; ++c) {
          const int x0 = c_lo + c, x1 = std::min(x0 + 1, cw - 1);
          const double su[4] = {double(u0[x0 * rows.ces]), double(u0[x1 * rows.ces]),
                                double(u1[x0 * rows.ces]), double(u1[x1 * rows.ces])};
          const double sv[4] = {double(v0[x0 * rows.ces]), double(v0[x1 * rows.ces]),
                                double(v1[x0 * rows.ces]), double(v1[x1 * rows.ces])};
          const double sy[4] = {yb0[x0 - c_lo], yb0[x1 - c_lo], yb1[x0 - c_lo], yb1[x1 - c_lo]};
          double mu_ = 0, mv_ = 0, my_ = 0;
          for (int k = 0; k < 4; ++k) {
            mu_ += 0.25 * su[k];
            mv_ += 0.25 * sv[k];
            my_ += 0.25 * sy[k];
          }
          double suy = 0, svy = 0, syy = 0;
          for (int k = 0; k < 4; ++k) {
            const double dy = sy[k] - my_;
            suy += (su[k] - mu_) * dy;
            svy += (sv[k] - mv_) * dy;
            syy += dy * dy;
          }
          const double den = syy + kChromaFromLumaEps;
          slope_u[c] = suy / den;
          slope_v[c] = svy / den;
        }
      }
      // This row's chroma and site luma interpolated between the two chroma rows, per column.
      for (int c = 0; c < c_n; ++c) {
        const int xc = (c_lo + c) * rows.ces;
        col_u[c] = wa * u0[xc] + ay * u1[xc];
        col_v[c] = wa * v0[xc] + ay * v1[xc];
        col_y[c] = wa * yb0[c] + ay * yb1[c];
      }
      auto pixel420 = [&](int i) {
        const int x = roi.x + i;
        const double fx = std::clamp(x * 0.5 + x_shift, 0.0, double(cw - 1));
        const int x0 = static_cast<int>(fx) - c_lo, x1 = std::min(x0 + c_lo + 1, cw - 1) - c_lo;
        const double ax = fx - (x0 + c_lo), bx = 1 - ax;
        const double d = ly[x * rows.y_es] - (bx * col_y[x0] + ax * col_y[x1]);
        store(i, bx * col_u[x0] + ax * col_u[x1] + slope_u[x0] * d,
              bx * col_v[x0] + ax * col_v[x1] + slope_v[x0] * d);
      };
      // The same values two pixels at a time where both lie inside the chroma plane. Co-sited:
      // an even pixel on its column (ax 0) and the odd one after it halfway. Centred: odd pixel
      // 2c + 1 and the even one after it, a quarter and three quarters from site c to c + 1.
      int i = 0;
      if (hc) {
        if (roi.x % 2 != 0)
          pixel420(i++);
        for (; i + 1 < roi.width && (roi.x + i) / 2 + 1 <= cw - 1; i += 2) {
          const int x = roi.x + i, c = x / 2 - c_lo;
          const double su = slope_u[c], sv = slope_v[c];
          const double d0 = ly[x * rows.y_es] - col_y[c];
          store(i, col_u[c] + su * d0, col_v[c] + sv * d0);
          const double d1 = ly[(x + 1) * rows.y_es] - (0.5 * col_y[c] + 0.5 * col_y[c + 1]);
          store(i + 1, 0.5 * col_u[c] + 0.5 * col_u[c + 1] + su * d1,
                0.5 * col_v[c] + 0.5 * col_v[c + 1] + sv * d1);
        }
      } else {
        if (roi.x % 2 == 0)
          pixel420(i++);
        for (; i + 1 < roi.width && (roi.x + i - 1) / 2 + 1 <= cw - 1; i += 2) {
          const int x = roi.x + i, c = (x - 1) / 2 - c_lo;
          const double su = slope_u[c], sv = slope_v[c];
          const double d0 = ly[x * rows.y_es] - (0.75 * col_y[c] + 0.25 * col_y[c + 1]);
          store(i, 0.75 * col_u[c] + 0.25 * col_u[c + 1] + su * d0,
                0.75 * col_v[c] + 0.25 * col_v[c + 1] + sv * d0);
          const double d1 = ly[(x + 1) * rows.y_es] - (0.25 * col_y[c] + 0.75 * col_y[c + 1]);
          store(i + 1, 0.25 * col_u[c] + 0.75 * col_u[c + 1] + su * d1,
                0.25 * col_v[c] + 0.75 * col_v[c + 1] + sv * d1);
        }
      }
      for (; i < roi.width; ++i)
        pixel420(i);
      continue;
    }
    // Packed co-sited 4:2:2: chroma is horizontal only at half resolution, luma at full. Where two
    // colours mix in odd pixel x (an edge between chroma columns c = x / 2 and c + 1), the luma
    // tells how much of each: t = (Y(x) - Y(x-1)) / (Y(x+1) - Y(x-1)), and for a mix that is linear
    // in the colour, chroma(c) + t (chroma(c+1) - chroma(c)) is the pixel's own chroma. Only where
    // the luma step is clear of the noise (kGuideMinStep); elsewhere t = 1/2, the bilinear value.
    const bool guide = rows.packed && hc;
    auto weight = [&](int x) { // x odd, x + 1 inside the row
      const int yl = ly[(x - 1) * rows.y_es], ym = ly[x * rows.y_es], yr = ly[(x + 1) * rows.y_es];
      if (!guide || std::abs(yr - yl) < kGuideMinStep)
        return 0.5;
      return std::clamp(static_cast<double>(ym - yl) / (yr - yl), 0.0, 1.0);
    };
    // Pixel i in general: fx is a multiple of 0.25 (0.5 co-sited, where ax is 0 or 0.5 and
    // (1 - ax) a + ax b is exactly a or a + (b - a) / 2 for small integers); the rows' weights
    // then give the bilinear value.
    auto pixel = [&](int i) {
      const double fx = std::clamp((roi.x + i) * 0.5 + x_shift, 0.0, double(cw - 1));
      const int x0 = static_cast<int>(fx), x1 = std::min(x0 + 1, cw - 1);
      const int c0 = x0 * rows.ces, c1 = x1 * rows.ces;
      double hu0 = u0[c0], hu1 = u1[c0], hv0 = v0[c0], hv1 = v1[c0];
      if (fx != x0) {
        const double t = hc ? weight(roi.x + i) : fx - x0;
        hu0 += t * (u0[c1] - u0[c0]);
        hu1 += t * (u1[c1] - u1[c0]);
        hv0 += t * (v0[c1] - v0[c0]);
        hv1 += t * (v1[c1] - v1[c0]);
      }
      store(i, wa * hu0 + ay * hu1, wa * hv0 + ay * hv1);
    };
    // Co-sited: the same values two pixels at a time where an even pixel and the odd one after it
    // lie inside the chroma plane (chroma column c and c + 1): no clamps.
    int i = 0;
    if (roi.x % 2 != 0)
      pixel(i++);
    for (; hc && i + 1 < roi.width && (roi.x + i) / 2 + 1 <= cw - 1; i += 2) {
      const int c0 = (roi.x + i) / 2 * rows.ces, c1 = c0 + rows.ces;
      const int a0 = u0[c0], a1 = u1[c0], b0 = v0[c0], b1 = v1[c0];
      store(i, wa * a0 + ay * a1, wa * b0 + ay * b1);
      const double t = weight(roi.x + i + 1);
      store(i + 1, wa * (a0 + t * (u0[c1] - a0)) + ay * (a1 + t * (u1[c1] - a1)),
            wa * (b0 + t * (v0[c1] - b0)) + ay * (b1 + t * (v1[c1] - b1)));
    }
    for (; i < roi.width; ++i)
      pixel(i);
  }
}

} // namespace

void greenMask(const ImageView &img, const GreenThresholds &t, const cv::Rect &roi_in, int step,
               cv::Mat &mask, bool simd) {
  step = std::max(1, step);
  const cv::Rect roi = roi_in & cv::Rect(0, 0, img.width, img.height);
  const int cols = roi.width > 0 ? (roi.width + step - 1) / step : 0;
  const int rows = roi.height > 0 ? (roi.height + step - 1) / step : 0;
  mask.create(rows, cols, CV_8UC1);
  if (rows == 0 || cols == 0 || !img.valid())
    return;
  const GreenTest test(t);
  switch (img.layout) {
  case PixelLayout::RGB:
    return maskRgb<3, 0, 1, 2>(img, test, roi, step, mask, simd);
  case PixelLayout::BGR:
    return maskRgb<3, 2, 1, 0>(img, test, roi, step, mask, simd);
  case PixelLayout::RGBx:
    return maskRgb<4, 0, 1, 2>(img, test, roi, step, mask, simd);
  case PixelLayout::BGRx:
    return maskRgb<4, 2, 1, 0>(img, test, roi, step, mask, simd);
  case PixelLayout::xRGB:
    return maskRgb<4, 1, 2, 3>(img, test, roi, step, mask, simd);
  case PixelLayout::xBGR:
    return maskRgb<4, 3, 2, 1>(img, test, roi, step, mask, simd);
  default:
    return maskYuv(img, test, roi, step, mask, simd);
  }
}

void greenMaskTiled(const ImageView &img, const GreenThresholds &t, int step, int tile_px,
                    cv::Mat &mask, cv::Mat &coarse, std::vector<std::uint8_t> &tiles, bool simd) {
  step = std::max(1, step);
  const cv::Rect full(0, 0, std::max(0, img.width), std::max(0, img.height));
  const int cols = (full.width + step - 1) / step, rows = (full.height + step - 1) / step;
  mask.create(rows, cols, CV_8UC1);
  if (rows == 0 || cols == 0 || !img.valid())
    return;
  const int cstep = 2 * step;
  const int T = std::max(cstep, tile_px / cstep * cstep); // tiles align with both grids
  greenMask(img, t, full, cstep, coarse, simd);
  const int tw = (full.width + T - 1) / T, th = (full.height + T - 1) / T;
  tiles.assign(static_cast<size_t>(tw) * th, 0);
  const int per = T / cstep; // coarse samples per tile side
  for (int j = 0; j < coarse.rows; ++j) {
    const std::uint8_t *c = coarse.ptr<std::uint8_t>(j);
    std::uint8_t *trow = &tiles[static_cast<size_t>(j / per) * tw];
    int i = 0;
    // Most of a frame is not green: skip 8 zero samples at a time.
    for (; i + 8 <= coarse.cols; i += 8) {
      std::uint64_t word;
      std::memcpy(&word, c + i, 8);
      if (word == 0)
        continue;
      for (int k = i; k < i + 8; ++k)
        if (c[k])
          trow[k / per] = 1;
    }
    for (; i < coarse.cols; ++i)
      if (c[i])
        trow[i / per] = 1;
  }
  greenMaskInTiles(img, t, step, tile_px, tiles, mask, simd);
}

void greenMaskInTiles(const ImageView &img, const GreenThresholds &t, int step, int tile_px,
                      const std::vector<std::uint8_t> &tiles, cv::Mat &mask, bool simd,
                      bool neighbours) {
  const int reach = neighbours ? 1 : 0;
  step = std::max(1, step);
  const cv::Rect full(0, 0, std::max(0, img.width), std::max(0, img.height));
  const int cols = (full.width + step - 1) / step, rows = (full.height + step - 1) / step;
  mask.create(rows, cols, CV_8UC1);
  if (rows == 0 || cols == 0 || !img.valid())
    return;
  mask.setTo(0);
  const int cstep = 2 * step;
  const int T = std::max(cstep, tile_px / cstep * cstep);
  const int tw = (full.width + T - 1) / T, th = (full.height + T - 1) / T;
  if (tiles.size() != static_cast<size_t>(tw) * th)
    return;
  // Tiles to compute: marked ones and their 8 neighbours, as runs along each tile row.
  for (int ty = 0; ty < th; ++ty) {
    int tx = 0;
    while (tx < tw) {
      auto need = [&](int x) {
        for (int dy = -reach; dy <= reach; ++dy)
          for (int dx = -reach; dx <= reach; ++dx) {
            const int yy = ty + dy, xx = x + dx;
            if (yy >= 0 && yy < th && xx >= 0 && xx < tw &&
                tiles[static_cast<size_t>(yy) * tw + xx])
              return true;
          }
        return false;
      };
      if (!need(tx)) {
        ++tx;
        continue;
      }
      const int x0 = tx;
      while (tx < tw && need(tx))
        ++tx;
      const cv::Rect run = cv::Rect(x0 * T, ty * T, (tx - x0) * T, T) & full;
      const cv::Rect mroi(run.x / step, run.y / step, (run.width + step - 1) / step,
                          (run.height + step - 1) / step);
      cv::Mat sub = mask(mroi & cv::Rect(0, 0, cols, rows));
      greenMask(img, t, run, step, sub, simd); // same size: writes into mask in place
    }
  }
}

namespace {

template <int BPP, int R, int G, int B>
void greennessRgb(const ImageView &img, const cv::Rect &roi, cv::Mat &out) {
  for (int j = 0; j < roi.height; ++j) {
    const std::uint8_t *p =
        img.plane[0] + static_cast<size_t>(roi.y + j) * img.stride[0] + roi.x * BPP;
    float *q = out.ptr<float>(j);
    for (int i = 0; i < roi.width; ++i, p += BPP)
      q[i] = static_cast<float>(2 * p[G] - p[R] - p[B]);
  }
}

} // namespace

void greenness(const ImageView &img, const cv::Rect &roi_in, cv::Mat &out) {
  const cv::Rect roi = roi_in & cv::Rect(0, 0, img.width, img.height);
  out.create(std::max(0, roi.height), std::max(0, roi.width), CV_32FC1);
  if (roi.area() <= 0 || !img.valid())
    return;
  if (!img.isYuv()) {
    switch (img.layout) { // constant channel offsets: the compiler vectorises the rows
    case PixelLayout::RGB:
      return greennessRgb<3, 0, 1, 2>(img, roi, out);
    case PixelLayout::BGR:
      return greennessRgb<3, 2, 1, 0>(img, roi, out);
    case PixelLayout::RGBx:
      return greennessRgb<4, 0, 1, 2>(img, roi, out);
    case PixelLayout::BGRx:
      return greennessRgb<4, 2, 1, 0>(img, roi, out);
    case PixelLayout::xRGB:
      return greennessRgb<4, 1, 2, 3>(img, roi, out);
    case PixelLayout::xBGR:
      return greennessRgb<4, 3, 2, 1>(img, roi, out);
    default:
      out.setTo(0);
      return;
    }
  }
  greennessYuv(img, roi, 0, out, nullptr);
}

namespace {

// Greenness and greenness + w x darkness in one pass over the pixels (the edge search needs
// both; reading the frame once saves the second pass of addDarknessRgb).
template <int BPP, int R, int G, int B>
void greennessAndDarknessRgb(const ImageView &img, const cv::Rect &roi, float w, cv::Mat &green,
                             cv::Mat &edge) {
  const float k = w / 3.0f, base = 255.0f * w;
  for (int j = 0; j < roi.height; ++j) {
    const std::uint8_t *p =
        img.plane[0] + static_cast<size_t>(roi.y + j) * img.stride[0] + roi.x * BPP;
    float *qg = green.ptr<float>(j), *qe = edge.ptr<float>(j);
    for (int i = 0; i < roi.width; ++i, p += BPP) {
      const float g = static_cast<float>(2 * p[G] - p[R] - p[B]);
      qg[i] = g;
      qe[i] = g + (base - k * static_cast<float>(p[R] + p[G] + p[B]));
    }
  }
}

} // namespace

void edgeImage(const ImageView &img, const cv::Rect &roi, double luma_weight, cv::Mat &out) {
  if (luma_weight == 0) {
    greenness(img, roi, out);
    return;
  }
  thread_local cv::Mat green; // the pair's other half, not wanted here
  greennessAndEdgeImage(img, roi, luma_weight, green, out);
}

void greennessAndEdgeImage(const ImageView &img, const cv::Rect &roi_in, double luma_weight,
                           cv::Mat &green, cv::Mat &edge) {
  const cv::Rect roi = roi_in & cv::Rect(0, 0, img.width, img.height);
  if (img.isYuv() && img.valid() && roi.area() > 0) {
    green.create(roi.height, roi.width, CV_32FC1);
    edge.create(roi.height, roi.width, CV_32FC1);
    return greennessYuv(img, roi, luma_weight, green, &edge);
  }
  if (!img.valid() || roi.area() <= 0) {
    greenness(img, roi_in, green);
    green.copyTo(edge);
    return;
  }
  green.create(roi.height, roi.width, CV_32FC1);
  edge.create(roi.height, roi.width, CV_32FC1);
  const float w = static_cast<float>(luma_weight);
  switch (img.layout) {
  case PixelLayout::RGB:
    return greennessAndDarknessRgb<3, 0, 1, 2>(img, roi, w, green, edge);
  case PixelLayout::BGR:
    return greennessAndDarknessRgb<3, 2, 1, 0>(img, roi, w, green, edge);
  case PixelLayout::RGBx:
    return greennessAndDarknessRgb<4, 0, 1, 2>(img, roi, w, green, edge);
  case PixelLayout::BGRx:
    return greennessAndDarknessRgb<4, 2, 1, 0>(img, roi, w, green, edge);
  case PixelLayout::xRGB:
    return greennessAndDarknessRgb<4, 1, 2, 3>(img, roi, w, green, edge);
  case PixelLayout::xBGR:
    return greennessAndDarknessRgb<4, 3, 2, 1>(img, roi, w, green, edge);
  default:
    green.setTo(0);
    edge.setTo(0);
    return;
  }
}

const cv::Mat &BlurredGreenness::over(const ImageView &img, const cv::Rect &box_in,
                                      const cv::Rect &also) {
  const cv::Rect frame(0, 0, std::max(0, img.width), std::max(0, img.height));
  const cv::Rect box = box_in & frame;
  auto grown = [&](const cv::Rect &b) {
    return cv::Rect(b.x - 2, b.y - 2, b.width + 4, b.height + 4) & frame;
  };
  const cv::Rect need = grown(box);
  reused_ = box.area() > 0 && !area_.empty() && (need & area_) == need;
  if (!reused_) {
    area_ = also.area() > 0 ? need | grown(also & frame) : need;
    if (luma_weight_ > 0)
      greennessAndEdgeImage(img, area_, luma_weight_, green_g_, green_);
    else
      greenness(img, area_, green_);
    if (green_.empty()) {
      blur_.release();
      blur_g_.release();
    } else if (luma_weight_ > 0) {
      // The greenness alone, blurred, too: the edge search's test that the band side is green
      // (the darkness term makes the arm's outline against dark tissue a step as well).
      cv::GaussianBlur(green_g_, blur_g_, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
      cv::GaussianBlur(green_, blur_, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
    } else {
      blur_g_.release();
      cv::GaussianBlur(green_, blur_, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
    }
  }
  if (box.area() <= 0 || blur_.empty()) {
    view_ = cv::Mat();
    view_g_ = cv::Mat();
    return view_;
  }
  const cv::Rect r(box.x - area_.x, box.y - area_.y, box.width, box.height);
  view_ = blur_(r);
  view_g_ = blur_g_.empty() ? cv::Mat() : blur_g_(r);
  return view_;
}

void pixelRgb(const ImageView &img, int x, int y, int &r, int &g, int &b) {
  if (!img.isYuv()) {
    const RgbOrder o = rgbOrder(img.layout);
    const std::uint8_t *p = img.plane[0] + static_cast<size_t>(y) * img.stride[0] + x * o.bpp;
    r = p[o.r];
    g = p[o.g];
    b = p[o.b];
    return;
  }
  int yv, u, v;
  chromaNearest(img, x, y, yv, u, v);
  YuvMatrix(img.bt709, img.full_range).rgb(yv, u, v, r, g, b);
}

} // namespace ring
} // namespace sf
