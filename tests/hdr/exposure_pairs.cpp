#include "exposure_pairs.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace sfhdrtest {

namespace {

void drawArm(cv::Mat &rad, cv::Mat &mask, int dx, double scale) {
  /* a diagonal tube with ring bands: bright bands at radiance ~2.5 (clipped in the long
   * frame), dark bands ~0.08 */
  const int w = rad.cols, h = rad.rows;
  mask = cv::Mat::zeros(rad.size(), CV_8U);
  const cv::Point2f a(0.15f * w + dx, 0.85f * h), b(0.75f * w + dx, 0.2f * h);
  const float radius = 0.07f * std::min(w, h) * static_cast<float>(scale) + 2.f;
  const cv::Point2f d = b - a;
  const float len = std::sqrt(d.dot(d));
  const cv::Point2f u = d / len;
  for (int y = 0; y < h; ++y) {
    cv::Vec3f *r = rad.ptr<cv::Vec3f>(y);
    uint8_t *m = mask.ptr<uint8_t>(y);
    for (int x = 0; x < w; ++x) {
      const cv::Point2f p(x + 0.5f, y + 0.5f);
      const cv::Point2f q = p - a;
      const float t = q.dot(u);
      if (t < 0 || t > len)
        continue;
      const float dist = std::fabs(q.x * u.y - q.y * u.x);
      if (dist > radius)
        continue;
      const float shade = std::sqrt(std::max(0.f, 1.f - (dist / radius) * (dist / radius)));
      const bool band = std::fmod(t, 0.2f * len) < 0.05f * len;
      const float base = band ? 2.5f : 0.35f;
      r[x] = cv::Vec3f(0.9f, 0.95f, 1.0f) * (base * (0.3f + 0.7f * shade));
      m[x] = 255;
    }
  }
}

} // namespace

cv::Mat exposeRadiance(const cv::Mat &radiance, double exposure, double noise, cv::RNG &rng) {
  cv::Mat out(radiance.size(), CV_8UC3);
  cv::Mat n(radiance.size(), CV_32FC3);
  rng.fill(n, cv::RNG::NORMAL, 0.0, noise);
  for (int y = 0; y < radiance.rows; ++y) {
    const cv::Vec3f *r = radiance.ptr<cv::Vec3f>(y);
    const cv::Vec3f *nz = n.ptr<cv::Vec3f>(y);
    cv::Vec3b *o = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < radiance.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        const double v = std::pow(std::min(1.0, exposure * r[x][c]), 1.0 / 2.2) * 255.0;
        o[x][c] = cv::saturate_cast<uint8_t>(v + nz[x][c]);
      }
  }
  return out;
}

Pair makePair(const PairSpec &spec) {
  cv::RNG rng(spec.seed);
  const int w = spec.size.width, h = spec.size.height;
  cv::Mat rad(spec.size, CV_32FC3);
  /* tissue: pinkish, smooth variation + fine texture, vignetting towards one corner */
  cv::Mat tex(cv::Size(std::max(1, w / 8), std::max(1, h / 8)), CV_32F);
  rng.fill(tex, cv::RNG::UNIFORM, 0.6, 1.4);
  cv::resize(tex, tex, spec.size, 0, 0, cv::INTER_CUBIC);
  cv::Mat fine(spec.size, CV_32F);
  rng.fill(fine, cv::RNG::UNIFORM, 0.85, 1.15);
  cv::GaussianBlur(fine, fine, cv::Size(0, 0), 1.2);
  for (int y = 0; y < h; ++y) {
    cv::Vec3f *r = rad.ptr<cv::Vec3f>(y);
    const float *t = tex.ptr<float>(y), *f = fine.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const float u = (x + 0.5f) / w, v = (y + 0.5f) / h;
      const float vign = 0.03f + 0.97f * std::pow(std::max(0.f, 1.f - 0.9f * (u * u + v * v)), 2.f);
      const float s = 0.55f * vign * t[x] * f[x] * (1.f + 0.15f * std::sin(40.f * u + 25.f * v));
      r[x] = cv::Vec3f(0.55f * s, 0.6f * s, 1.0f * s); /* BGR: reddish */
    }
  }
  /* specular highlights: radiance 2..5 with a ring structure inside */
  const int nspec = 6;
  for (int i = 0; i < nspec; ++i) {
    const cv::Point2f c(rng.uniform(0.1f, 0.9f) * w, rng.uniform(0.1f, 0.9f) * h);
    const float rr = rng.uniform(0.02f, 0.06f) * std::min(w, h) + 1.f;
    const float peak = rng.uniform(2.f, 5.f);
    const int x0 = std::max(0, static_cast<int>(c.x - 2 * rr)),
              x1 = std::min(w, static_cast<int>(c.x + 2 * rr) + 1);
    const int y0 = std::max(0, static_cast<int>(c.y - 2 * rr)),
              y1 = std::min(h, static_cast<int>(c.y + 2 * rr) + 1);
    for (int y = y0; y < y1; ++y) {
      cv::Vec3f *r = rad.ptr<cv::Vec3f>(y);
      for (int x = x0; x < x1; ++x) {
        const float d = std::hypot(x + 0.5f - c.x, y + 0.5f - c.y) / rr;
        const float g = std::exp(-d * d);
        const float ring = 0.75f + 0.25f * std::cos(9.f * d);
        r[x] += cv::Vec3f(1.f, 1.f, 1.f) * (peak * g * ring);
      }
    }
  }
  Pair p;
  cv::Mat rad_long = rad.clone(), rad_short = rad.clone();
  drawArm(rad_long, p.arm_long, 0, 1.0);
  drawArm(rad_short, p.arm_short, spec.motion_px, 1.0);
  p.radiance = rad_short;
  p.long_img = exposeRadiance(rad_long, 1.0, spec.noise, rng);
  p.short_img = exposeRadiance(rad_short, 1.0 / spec.ratio, spec.noise, rng);
  return p;
}

double overFraction(const cv::Mat &img) {
  cv::Mat mx;
  std::vector<cv::Mat> ch;
  cv::split(img, ch);
  mx = cv::max(ch[0], cv::max(ch[1], ch[2]));
  return cv::countNonZero(mx >= 254) / static_cast<double>(img.total());
}

double underFraction(const cv::Mat &img) {
  std::vector<cv::Mat> ch;
  cv::split(img, ch);
  cv::Mat mx = cv::max(ch[0], cv::max(ch[1], ch[2]));
  return cv::countNonZero(mx <= 2) / static_cast<double>(img.total());
}

cv::Mat toLayout(const cv::Mat &bgr, int channels, int off, bool swap_rb) {
  cv::Mat src = bgr;
  if (swap_rb)
    cv::cvtColor(bgr, src, cv::COLOR_BGR2RGB);
  if (channels == 3)
    return src.clone();
  cv::Mat out(bgr.size(), CV_8UC4);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t *s = src.ptr<uint8_t>(y);
    uint8_t *o = out.ptr<uint8_t>(y);
    for (int x = 0; x < bgr.cols; ++x) {
      o[4 * x + (off == 0 ? 3 : 0)] = 0x5a; /* recognisable padding */
      for (int c = 0; c < 3; ++c)
        o[4 * x + off + c] = s[3 * x + c];
    }
  }
  return out;
}

} // namespace sfhdrtest
