#include "ring/subpixel_edges.h"

#include "common/cpu_features.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

namespace sf {
namespace ring {

namespace {

// The bilinear interpolation of sampleBilinear at fx, fy (pixel-centre based), for callers that
// have checked 0 <= fx < cols - 1 and 0 <= fy < rows - 1 (where its clamps do nothing): the same
// arithmetic, so the same value.
inline float bilinearInterior(const float *data, size_t stride, double fx, double fy) {
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const double ax = fx - x0, ay = fy - y0;
  const float *r0 = data + static_cast<size_t>(y0) * stride + x0, *r1 = r0 + stride;
  return static_cast<float>((1 - ay) * ((1 - ax) * r0[0] + ax * r0[1]) +
                            ay * ((1 - ax) * r1[0] + ax * r1[1]));
}

inline bool interior(const cv::Mat &img, double fx, double fy) {
  return fx >= 0 && fy >= 0 && fx < img.cols - 1 && fy < img.rows - 1;
}

inline size_t floatStride(const cv::Mat &img) {
  return img.step[0] / sizeof(float);
}

// sampleBilinear with the interior test first (most samples of an edge search are interior).
inline float sampleFast(const cv::Mat &img, double x, double y) {
  if (interior(img, x - 0.5, y - 0.5))
    return bilinearInterior(img.ptr<float>(), floatStride(img), x - 0.5, y - 0.5);
  return sampleBilinear(img, x, y);
}

} // namespace

float sampleBilinear(const cv::Mat &img, double x, double y) {
  // Edge-based coordinates: the centre of pixel (i, j) is (i + 0.5, j + 0.5).
  double fx = std::clamp(x - 0.5, 0.0, double(img.cols - 1));
  double fy = std::clamp(y - 0.5, 0.0, double(img.rows - 1));
  const int x0 = std::min(static_cast<int>(fx), img.cols - 2 < 0 ? 0 : img.cols - 2);
  const int y0 = std::min(static_cast<int>(fy), img.rows - 2 < 0 ? 0 : img.rows - 2);
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const double ax = fx - x0, ay = fy - y0;
  const float *r0 = img.ptr<float>(y0), *r1 = img.ptr<float>(y1);
  return static_cast<float>((1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x1]) +
                            ay * ((1 - ax) * r1[x0] + ax * r1[x1]));
}

namespace {

#if defined(__x86_64__) && defined(__GNUC__)
#define SF_PROFILE_AVX2 1
// Four samples at a time with sampleBilinear's double arithmetic in the same order (mul and add,
// no FMA), so the same values; a group with a sample outside the interior (rounding at the
// ends) is left to the caller. Returns the number of samples done (a multiple of 4).
__attribute__((target("avx2"))) int profileAvx2(const float *data, size_t stride, int cols,
                                                int rows, cv::Point2d c, cv::Point2d dir,
                                                double step, int count, int mid, float *prof) {
  const __m256d vcx = _mm256_set1_pd(c.x), vcy = _mm256_set1_pd(c.y);
  const __m256d vdx = _mm256_set1_pd(dir.x), vdy = _mm256_set1_pd(dir.y);
  const __m256d vstep = _mm256_set1_pd(step), half = _mm256_set1_pd(0.5);
  const __m256d one = _mm256_set1_pd(1.0), zero = _mm256_setzero_pd();
  const __m256d xmax = _mm256_set1_pd(cols - 1), ymax = _mm256_set1_pd(rows - 1);
  const __m128i vstride = _mm_set1_epi32(static_cast<int>(stride)), one_i = _mm_set1_epi32(1);
  int k = 0;
  for (; k + 4 <= count; k += 4) {
    const __m256d kk = _mm256_set_pd(k + 3 - mid, k + 2 - mid, k + 1 - mid, k - mid);
    const __m256d t = _mm256_mul_pd(kk, vstep);
    const __m256d fx = _mm256_sub_pd(_mm256_add_pd(vcx, _mm256_mul_pd(t, vdx)), half);
    const __m256d fy = _mm256_sub_pd(_mm256_add_pd(vcy, _mm256_mul_pd(t, vdy)), half);
    const __m256d in = _mm256_and_pd(
        _mm256_and_pd(_mm256_cmp_pd(fx, zero, _CMP_GE_OQ), _mm256_cmp_pd(fy, zero, _CMP_GE_OQ)),
        _mm256_and_pd(_mm256_cmp_pd(fx, xmax, _CMP_LT_OQ), _mm256_cmp_pd(fy, ymax, _CMP_LT_OQ)));
    if (_mm256_movemask_pd(in) != 0xf)
      break;
    const __m128i x0 = _mm256_cvttpd_epi32(fx), y0 = _mm256_cvttpd_epi32(fy);
    const __m256d ax = _mm256_sub_pd(fx, _mm256_cvtepi32_pd(x0));
    const __m256d ay = _mm256_sub_pd(fy, _mm256_cvtepi32_pd(y0));
    const __m128i i00 = _mm_add_epi32(_mm_mullo_epi32(y0, vstride), x0);
    const __m128i i10 = _mm_add_epi32(i00, vstride);
    const __m256d v00 = _mm256_cvtps_pd(_mm_i32gather_ps(data, i00, 4));
    const __m256d v01 = _mm256_cvtps_pd(_mm_i32gather_ps(data, _mm_add_epi32(i00, one_i), 4));
    const __m256d v10 = _mm256_cvtps_pd(_mm_i32gather_ps(data, i10, 4));
    const __m256d v11 = _mm256_cvtps_pd(_mm_i32gather_ps(data, _mm_add_epi32(i10, one_i), 4));
    const __m256d bx = _mm256_sub_pd(one, ax), by = _mm256_sub_pd(one, ay);
    const __m256d top = _mm256_add_pd(_mm256_mul_pd(bx, v00), _mm256_mul_pd(ax, v01));
    const __m256d bot = _mm256_add_pd(_mm256_mul_pd(bx, v10), _mm256_mul_pd(ax, v11));
    const __m256d v = _mm256_add_pd(_mm256_mul_pd(by, top), _mm256_mul_pd(ay, bot));
    _mm_storeu_ps(prof + k, _mm256_cvtpd_ps(v));
  }
  return k;
}

#endif

} // namespace

void sampleProfilePortable(const cv::Mat &img, cv::Point2d c, cv::Point2d dir, double step,
                           int count, int mid, float *prof) {
  // The line's samples are all interior when both ends are (the interior is convex): then one
  // test for the profile instead of four clamps per sample (the clamped per-sample calls were
  // ~9 % of the detector's instructions). Coordinates as sampleBilinear computes them.
  const double t0 = (0 - mid) * step, t1 = (count - 1 - mid) * step;
  if (count > 0 && interior(img, c.x + t0 * dir.x - 0.5, c.y + t0 * dir.y - 0.5) &&
      interior(img, c.x + t1 * dir.x - 0.5, c.y + t1 * dir.y - 0.5)) {
    const float *data = img.ptr<float>();
    const size_t stride = floatStride(img);
    for (int k = 0; k < count; ++k) {
      const double t = (k - mid) * step;
      const double x = c.x + t * dir.x, y = c.y + t * dir.y;
      // Rounding may put an intermediate sample a hair outside although both ends are inside.
      prof[k] = interior(img, x - 0.5, y - 0.5) ? bilinearInterior(data, stride, x - 0.5, y - 0.5)
                                                : sampleBilinear(img, x, y);
    }
    return;
  }
  for (int k = 0; k < count; ++k) {
    const double t = (k - mid) * step;
    prof[k] = sampleBilinear(img, c.x + t * dir.x, c.y + t * dir.y);
  }
}

bool sampleProfileUsesAvx2() {
#ifdef SF_PROFILE_AVX2
  return cpuHasAvx2();
#else
  return false;
#endif
}

void sampleProfile(const cv::Mat &img, cv::Point2d c, cv::Point2d dir, double step, int count,
                   int mid, float *prof) {
#ifdef SF_PROFILE_AVX2
  // 32-bit gather offsets: images up to 2^31 floats (an edge box is far smaller).
  if (cpuHasAvx2() && img.total() * 2 < (size_t(1) << 31) && img.cols >= 2 && img.rows >= 2) {
    const int done = profileAvx2(img.ptr<float>(), floatStride(img), img.cols, img.rows, c, dir,
                                 step, count, mid, prof);
    for (int k = done; k < count; ++k) {
      const double t = (k - mid) * step;
      prof[k] = sampleFast(img, c.x + t * dir.x, c.y + t * dir.y);
    }
    return;
  }
#endif
  sampleProfilePortable(img, c, dir, step, count, mid, prof);
}

void undistortEdgePixels(const CameraModel &cam, std::vector<cv::Point2d> &pts) {
  if (!cam.valid || !cam.hasDistortion() || pts.empty())
    return;
  thread_local std::vector<cv::Point2d> shifted, und; // per edge: no fresh vectors
  shifted.resize(pts.size());
  for (size_t i = 0; i < pts.size(); ++i)
    shifted[i] = pts[i] - cv::Point2d(0.5, 0.5);
  const cv::Mat K(cam.K());
  cv::undistortPoints(shifted, und, K, cam.distCoeffs(), cv::noArray(), K,
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 1e-9));
  for (size_t i = 0; i < pts.size(); ++i)
    pts[i] = und[i] + cv::Point2d(0.5, 0.5);
}

namespace {

// Least-squares line through prof[k0..k1] (sample k at (k - mid) * step px), read at t px. The
// sums over the sample positions depend only on the range: computed once per edge point for
// the four reads of its two plateaus.
struct PlateauLine {
  int k0, k1, mid;
  double step, s0 = 0, s1 = 0, s2 = 0, det = 0;
  PlateauLine(int k0_, int k1_, int mid_, double step_) : k0(k0_), k1(k1_), mid(mid_), step(step_) {
    for (int k = k0; k <= k1; ++k) {
      const double x = (k - mid) * step;
      s0 += 1;
      s1 += x;
      s2 += x * x;
    }
    det = s0 * s2 - s1 * s1;
  }
  // Mean and slope of the line; the mean is its value at centre().
  void fit(const float *prof, double &mean, double &slope) const {
    double sv = 0, stv = 0;
    for (int k = k0; k <= k1; ++k) {
      const double x = (k - mid) * step;
      sv += prof[k];
      stv += x * prof[k];
    }
    mean = sv / std::max(1.0, s0);
    slope = std::abs(det) > 1e-12 ? (s0 * stv - s1 * sv) / det : 0.0;
  }
  double centre() const { return s1 / std::max(1.0, s0); }
  double at(const float *prof, double t) const {
    double sv = 0, stv = 0;
    for (int k = k0; k <= k1; ++k) {
      const double x = (k - mid) * step;
      sv += prof[k];
      stv += x * prof[k];
    }
    if (!(std::abs(det) > 1e-12))
      return sv / std::max(1.0, s0);
    const double slope = (s0 * stv - s1 * sv) / det;
    return (sv - slope * s1) / s0 + slope * t;
  }
};

// Least-squares line through n profile values linearly interpolated at equal steps from t0 to
// t1 px (prof[k] at (k - mid) * step, valid for k in [-ext, count + ext)), read at t px.
double followedLine(const float *prof, int count, int mid, int ext, double step, double t0,
                    double t1, int n, double t) {
  const double umin = -ext, umax = count + ext - 1.000001;
  double sx = 0, sv = 0, sxx = 0, sxv = 0;
  for (int j = 0; j < n; ++j) {
    const double x = n > 1 ? t0 + (t1 - t0) * j / (n - 1) : t0;
    const double u = std::clamp(x / step + mid, umin, umax);
    const int k = static_cast<int>(std::floor(u));
    const double v = prof[k] + (u - k) * (prof[k + 1] - prof[k]);
    sx += x;
    sv += v;
    sxx += x * x;
    sxv += x * v;
  }
  const double det = n * sxx - sx * sx;
  if (!(std::abs(det) > 1e-12))
    return sv / std::max(1, n);
  const double slope = (n * sxv - sx * sv) / det;
  return (sv - slope * sx) / n + slope * t;
}

// Nearest crossing of `level` (rising, k -> k + 1) to the centre, in px; 1e9 when none. Ties
// go to the lower k. Scanned outwards from the centre, stopping once no farther interval can
// hold a nearer crossing (the profile is searched up to four times per edge point).
double nearestCrossing(const float *prof, int count, int mid, double step, double level) {
  double best = 1e9;
  int best_k = -1;
  auto test = [&](int k) {
    if (k < 0 || k + 1 >= count || !(prof[k] < level && prof[k + 1] >= level))
      return;
    const double t = (k - mid + (level - prof[k]) / (prof[k + 1] - prof[k])) * step;
    if (std::abs(t) < std::abs(best) || (std::abs(t) == std::abs(best) && k < best_k)) {
      best = t;
      best_k = k;
    }
  };
  // Interval k spans t in [(k - mid), (k + 1 - mid)] * step: at distance d from the centre lie
  // k = mid - 1 - d and k = mid + d, no crossing in them is nearer than d * step.
  const int dmax = std::max(mid, count - mid);
  for (int d = 0; d <= dmax; ++d) {
    if (best_k >= 0 && d * step > std::abs(best))
      break;
    test(mid - 1 - d);
    test(mid + d);
  }
  return best;
}

} // namespace

bool refineEdgePoint(const cv::Mat &G, cv::Point2d q, cv::Point2d dir, const EdgeSearchParams &p,
                     cv::Point2d &out, double *slope_shift, cv::Point2d *out_dir,
                     double *out_contrast, PlateauReadings *readings) {
  if (readings)
    readings->valid = false;
  // Prefer the local gradient direction; keep the predicted one when the gradient is weak or
  // points the other way (e.g. inside a highlight).
  const double gx = sampleFast(G, q.x + 1, q.y) - sampleFast(G, q.x - 1, q.y);
  const double gy = sampleFast(G, q.x, q.y + 1) - sampleFast(G, q.x, q.y - 1);
  const double gn = std::hypot(gx, gy);
  if (gn > 0.5 * p.min_contrast / p.half_window) {
    const cv::Point2d g(gx / gn, gy / gn);
    if (g.dot(dir) > 0.5)
      dir = g;
  }
  const int m = static_cast<int>(std::ceil(p.half_window / p.step));
  const int count = std::min(2 * m + 1, 255);
  const int mid = count / 2;
  // The second pass samples `ext` more on each side so that the plateau windows can follow
  // the crossing (follow_crossing).
  const bool follow = p.sloped_plateaus && p.follow_crossing;
  const int ext = follow ? std::min(static_cast<int>(std::ceil(p.follow_margin / p.step)), 64) : 0;
  float buf[256 + 128];
  float *prof = buf + 64; // the central count samples; buf[64 - ext .. 64 + count + ext)
  // Two passes: the second re-centres the profile on the first crossing, so that both plateaus
  // (band and background) lie inside the window and the mid-level is unbiased.
  cv::Point2d c = q;
  double moved = 0;
  const int off = std::min(mid, static_cast<int>(std::lround(2.0 / p.step)));
  const int k_in = std::min(mid, static_cast<int>(std::lround(p.plateau_from / p.step)));
  const int k_out = std::min(mid, static_cast<int>(std::lround(p.plateau_to / p.step)));
  const PlateauLine low(mid - k_out, mid - k_in, mid, p.step),
      high(mid + k_in, mid + k_out, mid, p.step);
  for (int pass = 0; pass < 2; ++pass) {
    if (pass == 1 && ext > 0)
      sampleProfile(G, c, dir, p.step, count + 2 * ext, mid + ext, prof - ext);
    else
      sampleProfile(G, c, dir, p.step, count, mid, prof);
    float lo = 1e30f, hi = -1e30f;
    for (int k = 0; k < count; ++k) {
      lo = std::min(lo, prof[k]);
      hi = std::max(hi, prof[k]);
    }
    if (hi - lo < p.min_contrast || hi < p.min_band_level)
      return false;
    // First pass: halfway between the darkest and greenest sample. Second pass (centred on the
    // first crossing): the levels of the two plateaus next to the crossing (not the extremes,
    // so that a highlight's peak farther inside the band does not pull the level up).
    double best, shift = 0;
    if (pass == 0) {
      best = nearestCrossing(prof, count, mid, p.step, 0.5 * (lo + hi));
    } else {
      const double flat_level = 0.5 * (prof[mid - off] + prof[mid + off]);
      best = nearestCrossing(prof, count, mid, p.step, flat_level);
      if (out_contrast)
        *out_contrast = prof[mid + off] - prof[mid - off];
      if (readings && slope_shift && p.sloped_plateaus && k_out - k_in >= 2 &&
          std::abs(best) <= p.half_window - p.step) {
        PlateauReadings &r = *readings;
        low.fit(prof, r.low_mean, r.low_slope);
        high.fit(prof, r.high_mean, r.high_slope);
        r.low_at = low.centre();
        r.high_at = high.centre();
        r.crossing = best;
        r.flat_level = flat_level;
        // The profile's slope over the interval that holds the crossing.
        const int kc = std::clamp(static_cast<int>(std::floor(best / p.step)) + mid, 0, count - 2);
        r.crossing_slope = (prof[kc + 1] - prof[kc]) / p.step;
        // A profile that leaves the image reads clamped (replicated) samples: no slopes there.
        const double t0 = -mid * p.step, t1 = (count - 1 - mid) * p.step;
        r.valid = r.crossing_slope > 1e-6 &&
                  interior(G, c.x + t0 * dir.x - 0.5, c.y + t0 * dir.y - 0.5) &&
                  interior(G, c.x + t1 * dir.x - 0.5, c.y + t1 * dir.y - 0.5);
      }
      if (p.sloped_plateaus && k_out - k_in >= 2 && std::abs(best) < 1e8) {
        // A blurred step between two sloped plateaus L(t) (t < 0) and H(t) (t > 0) crosses
        // (L(-m) + H(m)) / 2 at the edge, m = E|u| of the blur kernel (0.8 sigma for a Gaussian;
        // checked on exact blurred profiles, halfarc8): exact to first order in the slopes, where
        // flat levels read 2 px away are off by the slope difference. level_offset 0.5 px was
        // chosen on the benchmark with the fixed windows, whose tails shift the optimum.
        double t = best;
        for (int it = 0; it < (follow ? p.follow_iterations : 2) && std::abs(t) < 1e8; ++it) {
          double level;
          if (follow) {
            // The windows 2-3 px from the current crossing, not from the profile's centre: the
            // blur's tails reach into them, so lines fitted at a fixed place relative to the
            // first pass's (slope-biased) crossing moved the result with it.
            const int n = k_out - k_in + 1;
            const double o = p.level_offset;
            level = 0.5 * (followedLine(prof, count, mid, ext, p.step, t - p.plateau_to,
                                        t - p.plateau_from, n, t - o) +
                           followedLine(prof, count, mid, ext, p.step, t + p.plateau_from,
                                        t + p.plateau_to, n, t + o));
          } else {
            level = 0.5 * (low.at(prof, t - p.level_offset) + high.at(prof, t + p.level_offset));
          }
          t = nearestCrossing(prof, count, mid, p.step, level);
        }
        if (std::abs(t) <= p.half_window - p.step)
          shift = t - best;
      }
    }
    if (std::abs(best) > p.half_window - p.step)
      return false;
    c += best * dir;
    moved += best;
    if (pass == 1) {
      // The caller may smooth the shifts along the edge (the slopes are noisy per point, the
      // shading varies slowly along it); otherwise apply it here.
      if (slope_shift)
        *slope_shift = shift;
      else
        c += shift * dir;
    }
  }
  if (std::abs(moved) > p.half_window)
    return false;
  out = c;
  if (out_dir)
    *out_dir = dir;
  return true;
}

namespace {

// The shifts of EdgeSearchParams::proportional_shading, replacing the independent rule's where a
// point has readings. Per point i, with contrast C = H - L of its windows:
//   low slope = kappa_i L + tau C,  high slope = kappa_i H + tau C,
// kappa_i the shading, tau the blurred step's own tails (one per edge). For a given tau, kappa_i
// is the least-squares value a_i - tau b_i; tau then minimises the remaining residuals over the
// edge (a linear least-squares problem in one unknown).
void proportionalShadingShifts(const std::vector<PlateauReadings> &pl, const EdgeSearchParams &p,
                               std::vector<double> &shifts) {
  double num = 0, den = 0;
  for (const PlateauReadings &r : pl) {
    if (!r.valid)
      continue;
    const double L = r.low_mean, H = r.high_mean, C = H - L, D = L * L + H * H;
    if (!(D > 1e-9))
      continue;
    const double a = (L * r.low_slope + H * r.high_slope) / D, b = C * (L + H) / D;
    const double u1 = r.low_slope - a * L, w1 = C - b * L;
    const double u2 = r.high_slope - a * H, w2 = C - b * H;
    num += u1 * w1 + u2 * w2;
    den += w1 * w1 + w2 * w2;
  }
  const double tau = den > 1e-12 ? num / den : 0.0;
  const double o = p.level_offset;
  for (size_t i = 0; i < pl.size(); ++i) {
    const PlateauReadings &r = pl[i];
    if (!r.valid)
      continue;
    const double L = r.low_mean, H = r.high_mean, C = H - L, D = L * L + H * H;
    if (!(D > 1e-9))
      continue;
    const double kappa = (L * (r.low_slope - tau * C) + H * (r.high_slope - tau * C)) / D;
    const double t = r.crossing;
    const double level =
        0.5 * (L * (1 + kappa * (t - o - r.low_at)) + H * (1 + kappa * (t + o - r.high_at)));
    const double s = (level - r.flat_level) / r.crossing_slope;
    shifts[i] = std::abs(t + s) <= p.half_window - p.step ? s : 0.0;
  }
}

} // namespace

int subpixelEdgesAlongEllipse(const cv::Mat &G, cv::Point origin, const Ellipse &e, double phi0,
                              double phi1, const CameraModel *cam, const EdgeSearchParams &p,
                              std::vector<cv::Point2d> &out, std::vector<double> *out_phase,
                              int *inside_votes, std::vector<float> *out_contrast,
                              const cv::Mat *band_check) {
  if (G.empty() || !e.valid() || !(phi1 > phi0))
    return 0;
  const bool distort = cam && cam->valid && cam->hasDistortion();
  // Phase step for ~spacing px of arc (the arc speed is at least b).
  const double circumference =
      CV_PI * (3 * (e.a + e.b) - std::sqrt((3 * e.a + e.b) * (e.a + 3 * e.b)));
  const int n = std::clamp(
      static_cast<int>((phi1 - phi0) / (2 * CV_PI) * circumference / p.spacing), 1, 20000);
  // Per-thread scratch, like the shifts below: this runs for every edge and pass of a frame.
  thread_local std::vector<cv::Point2d> found;
  thread_local std::vector<double> phs;
  found.clear();
  phs.clear();
  found.reserve(n);
  // Scratch of the slope shifts (per thread: the detector may run in several elements).
  thread_local std::vector<double> shifts, smooth, contrasts;
  thread_local std::vector<cv::Point2d> dirs;
  thread_local std::vector<PlateauReadings> plateaus;
  shifts.clear();
  contrasts.clear();
  dirs.clear();
  plateaus.clear();
  const bool proportional = p.sloped_plateaus && p.proportional_shading;
  const bool check = band_check && !band_check->empty() && band_check->size() == G.size();
  // Ellipse::point and normal, with the rotation's and the phase's sines computed once each.
  const double ct = std::cos(e.theta), st = std::sin(e.theta);
  for (int i = 0; i < n; ++i) {
    const double phi = phi0 + (phi1 - phi0) * (i + 0.5) / n;
    const double cp = std::cos(phi), sp = std::sin(phi);
    const double ex = e.a * cp, ey = e.b * sp, nx = e.b * cp, ny = e.a * sp;
    const double nl = std::hypot(nx, ny);
    cv::Point2d pu(e.cx + ct * ex - st * ey, e.cy + st * ex + ct * ey);
    cv::Point2d nu((ct * nx - st * ny) / nl, (st * nx + ct * ny) / nl);
    cv::Point2d pd = pu, dir = nu;
    if (distort) {
      const double x = (pu.x - 0.5 - cam->cx) / cam->fx, y = (pu.y - 0.5 - cam->cy) / cam->fy;
      const double x2 = (pu.x + nu.x - 0.5 - cam->cx) / cam->fx,
                   y2 = (pu.y + nu.y - 0.5 - cam->cy) / cam->fy;
      const cv::Point2d d1 = cam->distort({x, y}), d2 = cam->distort({x2, y2});
      pd = {cam->fx * d1.x + cam->cx + 0.5, cam->fy * d1.y + cam->cy + 0.5};
      const cv::Point2d pd2(cam->fx * d2.x + cam->cx + 0.5, cam->fy * d2.y + cam->cy + 0.5);
      dir = pd2 - pd;
      dir *= 1.0 / std::max(1e-9, std::hypot(dir.x, dir.y));
    }
    const cv::Point2d local(pd.x - origin.x, pd.y - origin.y);
    if (local.x < 1 || local.y < 1 || local.x > G.cols - 1 || local.y > G.rows - 1)
      continue;
    // The band may lie on either side of the edge: search from the background into the band,
    // i.e. up the greenness gradient; the sign is decided by the profile itself.
    cv::Point2d r;
    const double gx = sampleFast(G, local.x + dir.x, local.y + dir.y) -
                      sampleFast(G, local.x - dir.x, local.y - dir.y);
    const cv::Point2d d = gx >= 0 ? dir : -dir;
    double shift = 0, contrast = 0;
    cv::Point2d rd;
    PlateauReadings pr;
    if (!refineEdgePoint(G, local, d, p, r, &shift, &rd, out_contrast ? &contrast : nullptr,
                         proportional ? &pr : nullptr))
      continue;
    if (check) {
      // refineEdgePoint's tests on the greenness, over +-half_window along the found point's
      // profile (0.5 px apart: these are level tests, not the crossing).
      const int m = std::max(1, static_cast<int>(std::ceil(p.half_window / 0.5)));
      float lo = 1e30f, hi = -1e30f;
      for (int k = -m; k <= m; ++k) {
        const double t = k * p.half_window / m;
        const float v = sampleFast(*band_check, r.x + t * rd.x, r.y + t * rd.y);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      if (hi - lo < p.min_contrast || hi < p.min_band_level)
        continue;
    }
    found.emplace_back(r.x + origin.x, r.y + origin.y);
    shifts.push_back(shift);
    if (proportional)
      plateaus.push_back(pr);
    if (out_contrast)
      contrasts.push_back(contrast);
    dirs.push_back(rd);
    if (inside_votes && gx < 0)
      ++*inside_votes;
    phs.push_back(phi);
  }
  if (proportional)
    proportionalShadingShifts(plateaus, p, shifts);
  // The plateau-slope shifts, averaged over +-shift_smoothing neighbours along the edge.
  const int ns = static_cast<int>(found.size()), hw = std::max(0, p.shift_smoothing);
  smooth.assign(ns, 0.0);
  double run = 0;
  int lo = 0, hi = -1;
  for (int i = 0; i < ns; ++i) {
    while (hi < std::min(ns - 1, i + hw))
      run += shifts[++hi];
    while (lo < i - hw)
      run -= shifts[lo++];
    smooth[i] = run / (hi - lo + 1);
  }
  for (int i = 0; i < ns; ++i)
    found[i] += smooth[i] * dirs[i];
  if (out_contrast) { // the same running mean over the contrasts
    run = 0;
    lo = 0;
    hi = -1;
    for (int i = 0; i < ns; ++i) {
      while (hi < std::min(ns - 1, i + hw))
        run += contrasts[++hi];
      while (lo < i - hw)
        run -= contrasts[lo++];
      out_contrast->push_back(static_cast<float>(run / (hi - lo + 1)));
    }
  }
  if (distort)
    undistortEdgePixels(*cam, found);
  for (size_t i = 0; i < found.size(); ++i) {
    out.push_back(found[i]);
    if (out_phase)
      out_phase->push_back(phs[i]);
  }
  return static_cast<int>(found.size());
}

} // namespace ring
} // namespace sf
