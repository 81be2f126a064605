#include "specular/miyazaki.h"

#include "specular/pixel_access.h"

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sf {
namespace specular {

namespace {
constexpr float kSqrt3_2 = 0.86602540378f;
constexpr float kInvSqrt3 = 0.57735026919f;
} // namespace

cv::Vec3f rgbToM(const cv::Vec3f &c) {
  return {c[0] - 0.5f * c[1] - 0.5f * c[2], kSqrt3_2 * (c[1] - c[2]), (c[0] + c[1] + c[2]) / 3.0f};
}

cv::Vec3f mToRgb(const cv::Vec3f &m) {
  return {m[2] + (2.0f / 3.0f) * m[0], m[2] - m[0] / 3.0f + m[1] * kInvSqrt3,
          m[2] - m[0] / 3.0f - m[1] * kInvSqrt3};
}

namespace {

/* Per 8 pixels (one half of a 16-pixel block): 4 s^2 = (2R-G-B)^2 + 3 (G-B)^2 as two int32x4
 * and R+G+B as two float32x4. */
#if CV_SIMD128
inline void mSpaceHalf(const cv::v_uint16x8 &r, const cv::v_uint16x8 &g, const cv::v_uint16x8 &b,
                       cv::v_float32x4 &s4a, cv::v_float32x4 &s4b, cv::v_float32x4 &suma,
                       cv::v_float32x4 &sumb) {
  const cv::v_int16x8 ri = cv::v_reinterpret_as_s16(r), gi = cv::v_reinterpret_as_s16(g),
                      bi = cv::v_reinterpret_as_s16(b);
  const cv::v_int16x8 A = ri + ri - gi - bi, B = gi - bi;
  cv::v_int16x8 z0, z1;
  cv::v_zip(A, B, z0, z1);
  const cv::v_int16x8 B3 = B + B + B;
  cv::v_int16x8 w0, w1;
  cv::v_zip(A, B3, w0, w1);
  s4a = cv::v_cvt_f32(cv::v_dotprod(z0, w0));
  s4b = cv::v_cvt_f32(cv::v_dotprod(z1, w1));
  const cv::v_uint16x8 sum = r + g + b;
  cv::v_uint32x4 sa, sb;
  cv::v_expand(sum, sa, sb);
  suma = cv::v_cvt_f32(cv::v_reinterpret_as_s32(sa));
  sumb = cv::v_cvt_f32(cv::v_reinterpret_as_s32(sb));
}
#endif

template <int CN> void ratioRowU8(const uint8_t *p, uint16_t *q, int w, float s_floor) {
  int x = 0;
#if CV_SIMD128
  /* q = m3 / s * 256 = (sum / 3) * 256 / (sqrt(4 s^2) / 2) */
  const cv::v_float32x4 vscale = cv::v_setall_f32(512.0f / 3.0f);
  const cv::v_float32x4 vfloor = cv::v_setall_f32(4 * s_floor * s_floor);
  const cv::v_float32x4 vmaxq = cv::v_setall_f32(65535.0f);
  for (; x + 16 <= w; x += 16, p += 16 * CN) {
    cv::v_uint8x16 a, b, c, d;
    if constexpr (CN == 4)
      cv::v_load_deinterleave(p, a, b, c, d);
    else
      cv::v_load_deinterleave(p, a, b, c);
    cv::v_uint16x8 al, ah, bl, bh, cl, ch;
    cv::v_expand(a, al, ah);
    cv::v_expand(b, bl, bh);
    cv::v_expand(c, cl, ch);
    cv::v_float32x4 s4[4], sm[4];
    mSpaceHalf(al, bl, cl, s4[0], s4[1], sm[0], sm[1]);
    mSpaceHalf(ah, bh, ch, s4[2], s4[3], sm[2], sm[3]);
    cv::v_int32x4 qi[4];
    for (int i = 0; i < 4; ++i) {
      cv::v_float32x4 v = sm[i] * vscale * cv::v_invsqrt(cv::v_max(s4[i], cv::v_setall_f32(1e-6f)));
      v = cv::v_select(s4[i] >= vfloor, cv::v_min(v, vmaxq), vmaxq);
      qi[i] = cv::v_round(v);
    }
    cv::v_store(q + x, cv::v_pack_u(qi[0], qi[1]));
    cv::v_store(q + x + 8, cv::v_pack_u(qi[2], qi[3]));
  }
#endif
  for (; x < w; ++x, p += CN) {
    const float A = 2.0f * p[0] - p[1] - p[2], B = (float)p[1] - p[2];
    const float s4 = A * A + 3 * B * B;
    const float sum = (float)p[0] + p[1] + p[2];
    q[x] = s4 >= 4 * s_floor * s_floor
               ? (uint16_t)std::min(65535.0f, std::nearbyint(sum * (512.0f / 3.0f) / std::sqrt(s4)))
               : 65535;
  }
}

template <int CN>
void clampRowU8(const uint8_t *p, const uint16_t *qd, uint8_t *o, uint8_t *rm, int w,
                float qscale) {
  int x = 0;
#if CV_SIMD128
  /* m3_d = min(m3, q_d s): d = m3 - m3_d = max(sum/3 - q_d/256 * sqrt(4 s^2)/2, 0). */
  const cv::v_float32x4 vthird = cv::v_setall_f32(1.0f / 3.0f);
  const cv::v_float32x4 vq = cv::v_setall_f32(qscale * 0.5f);
  const cv::v_float32x4 vzero = cv::v_setzero_f32();
  const cv::v_uint32x4 vnone = cv::v_setall_u32(65535);
  for (; x + 16 <= w; x += 16, p += 16 * CN, o += 16 * CN) {
    cv::v_uint8x16 a, b, c, d;
    if constexpr (CN == 4)
      cv::v_load_deinterleave(p, a, b, c, d);
    else
      cv::v_load_deinterleave(p, a, b, c);
    cv::v_uint16x8 al, ah, bl, bh, cl, ch;
    cv::v_expand(a, al, ah);
    cv::v_expand(b, bl, bh);
    cv::v_expand(c, cl, ch);
    cv::v_float32x4 s4[4], sm[4];
    mSpaceHalf(al, bl, cl, s4[0], s4[1], sm[0], sm[1]);
    mSpaceHalf(ah, bh, ch, s4[2], s4[3], sm[2], sm[3]);
    cv::v_uint32x4 qq[4];
    cv::v_expand(cv::v_load(qd + x), qq[0], qq[1]);
    cv::v_expand(cv::v_load(qd + x + 8), qq[2], qq[3]);
    cv::v_int32x4 di[4];
    for (int i = 0; i < 4; ++i) {
      const cv::v_float32x4 qf = cv::v_cvt_f32(cv::v_reinterpret_as_s32(qq[i]));
      const cv::v_float32x4 sq = s4[i] * cv::v_invsqrt(cv::v_max(s4[i], cv::v_setall_f32(1e-6f)));
      cv::v_float32x4 dv = cv::v_max(sm[i] * vthird - qf * vq * sq, vzero);
      dv = cv::v_select(cv::v_reinterpret_as_f32(qq[i] == vnone), vzero, dv);
      di[i] = cv::v_round(dv);
    }
    const cv::v_uint8x16 dd = cv::v_pack(cv::v_pack_u(di[0], di[1]), cv::v_pack_u(di[2], di[3]));
    a = a - dd;
    b = b - dd;
    c = c - dd;
    if constexpr (CN == 4)
      cv::v_store_interleave(o, a, b, c, d);
    else
      cv::v_store_interleave(o, a, b, c);
    if (rm)
      cv::v_store(rm + x, dd);
  }
#endif
  for (; x < w; ++x, p += CN, o += CN) {
    const float A = 2.0f * p[0] - p[1] - p[2], B = (float)p[1] - p[2];
    const float s = 0.5f * std::sqrt(A * A + 3 * B * B);
    const float m3 = ((float)p[0] + p[1] + p[2]) * (1.0f / 3);
    const float dv = qd[x] == 65535 ? 0.0f : std::max(0.0f, m3 - qd[x] * qscale * s);
    const int dd = std::min(255, (int)std::nearbyint(dv));
    for (int c = 0; c < 3; ++c)
      o[c] = (uint8_t)std::max(0, p[c] - dd);
    if (CN == 4)
      o[3] = p[3];
    if (rm)
      rm[x] = (uint8_t)dd;
  }
}

} // namespace

template <typename Out> void Miyazaki::run(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  const int step = in.channels();
  const int ostep = out.type() == CV_32FC3 ? 3 : out.channels();
  const bool four = step == 4 && ostep == 4;
  const float s_floor = (float)params_.min_saturation;
  /* q_d in 8.8 fixed point, widened by the noise tolerance. */
  const float qscale = (float)(1.0 + params_.tolerance) / 256.0f;
  q_.create(in.size(), CV_16UC1);
  /* Pass 1: the ratio q = m3 / s per pixel (8.8 fixed point; 65535 = does not vote). */
  for (int y = 0; y < in.rows; ++y) {
    if (four)
      ratioRowU8<4>(in.ptr<uint8_t>(y), q_.ptr<uint16_t>(y), in.cols, s_floor);
    else if (step == 4)
      ratioRowU8<4>(in.ptr<uint8_t>(y), q_.ptr<uint16_t>(y), in.cols, s_floor);
    else
      ratioRowU8<3>(in.ptr<uint8_t>(y), q_.ptr<uint16_t>(y), in.cols, s_floor);
  }
  /* The filter in M space: local minimum of the ratio (a separable rectangle erosion). */
  const int k = 2 * params_.radius + 1;
  cv::erode(q_, qmin_, cv::getStructuringElement(cv::MORPH_RECT, {k, k}), {-1, -1}, 1,
            cv::BORDER_REPLICATE);
  /* Pass 2: m3_d = min(m3, q_d s); back to RGB. Only m3 changed, so the inverse rotation
   * subtracts m3 - m3_d from every channel (hue and saturation are kept). */
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t>(y);
    const uint16_t *qd = qmin_.ptr<uint16_t>(y);
    uint8_t *rm = removed ? removed->ptr<uint8_t>(y) : nullptr;
    if constexpr (std::is_same<Out, float>::value) {
      float *o = out.ptr<float>(y);
      for (int x = 0; x < in.cols; ++x, p += step, o += ostep) {
        const cv::Vec3f mv = rgbToM(cv::Vec3f(p[0], p[1], p[2]));
        const float s = std::sqrt(mv[0] * mv[0] + mv[1] * mv[1]);
        /* No voter in the window (achromatic surroundings): nothing to compare with, keep. */
        const float m3d = qd[x] == 65535 ? mv[2] : std::min(mv[2], qd[x] * qscale * s);
        const cv::Vec3f rgb = mToRgb(cv::Vec3f(mv[0], mv[1], m3d));
        for (int c = 0; c < 3; ++c)
          o[c] = rgb[c] * (1.0f / 255.0f);
        if (rm)
          rm[x] = clampU8((int)(mv[2] - m3d + 0.5f));
      }
    } else {
      uint8_t *o = out.ptr<uint8_t>(y);
      if (four)
        clampRowU8<4>(p, qd, o, rm, in.cols, qscale);
      else
        clampRowU8<3>(p, qd, o, rm, in.cols, qscale);
    }
  }
}

void Miyazaki::apply(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  colourPixelStep(in);
  checkOutput(in, out);
  if (removed)
    removed->create(in.size(), CV_8UC1);
  if (out.type() == CV_32FC3)
    run<float>(in, out, removed);
  else
    run<uint8_t>(in, out, removed);
}

} // namespace specular
} // namespace sf
