#include "synth/tissue_texture.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace sf::synth {

namespace {

// Smooth value noise with the given feature size (texels): random grid, bicubic upsampling.
cv::Mat1f octave(cv::RNG &rng, int size, int feature) {
  const int n = std::max(2, size / std::max(1, feature)) + 3;
  cv::Mat1f g(n, n);
  rng.fill(g, cv::RNG::UNIFORM, -1.0, 1.0);
  cv::Mat1f big;
  const double scale = (double)size / (n - 3);
  cv::resize(g, big, cv::Size(), scale, scale, cv::INTER_CUBIC);
  const int off = (int)std::round(1.5 * scale);
  return big(cv::Rect(off, off, size, size)).clone();
}

cv::Mat1f fractal(cv::RNG &rng, int size, int feature, int octaves) {
  cv::Mat1f acc(size, size, 0.0f);
  double amp = 1.0, sum = 0;
  for (int o = 0; o < octaves && feature >= 2; ++o, feature /= 2, amp *= 0.55) {
    acc += octave(rng, size, feature) * amp;
    sum += amp;
  }
  return acc / sum;
}

void drawVessel(cv::Mat1f &v, cv::RNG &rng, cv::Point2d p, double dir, double width, int depth) {
  const double step = 3.0;
  const int n = 40 + rng.uniform(0, 200);
  double turn = 0;
  for (int i = 0; i < n && width > 0.6; ++i) {
    turn = 0.8 * turn + rng.gaussian(0.025);
    dir += turn;
    const cv::Point2d q = p + step * cv::Point2d(std::cos(dir), std::sin(dir));
    cv::line(v, cv::Point(cvRound(p.x * 4), cvRound(p.y * 4)),
             cv::Point(cvRound(q.x * 4), cvRound(q.y * 4)), cv::Scalar(1.0),
             std::max(1, (int)std::round(width)), cv::LINE_AA, 2);
    p = q;
    width *= 0.996;
    if (depth < 3 && rng.uniform(0.0, 1.0) < 0.025)
      drawVessel(v, rng, p, dir + (rng.uniform(0, 2) ? 0.7 : -0.7), width * 0.65, depth + 1);
    if (p.x < -50 || p.y < -50 || p.x > v.cols + 50 || p.y > v.rows + 50)
      break;
  }
}

} // namespace

TissueTexture makeTissueTexture(const TissueSpec &spec, uint64_t seed) {
  const int N = spec.texture_size;
  cv::RNG rng(seed * 0x9E3779B97F4A7C15ull + 12345);
  // Feature sizes in mm converted to texels.
  auto tex = [&](double mm) { return std::max(2, (int)std::lround(mm / spec.texel_mm)); };
  cv::Mat1f bright = fractal(rng, N, tex(12.0), 5);
  cv::Mat1f hue = fractal(rng, N, tex(20.0), 3);
  cv::Mat1f grain = octave(rng, N, tex(0.6));
  cv::Mat1f wet = fractal(rng, N, tex(6.0), 3);
  cv::Mat1f sparkle = octave(rng, N, tex(0.35));

  cv::Mat1f vessels(N, N, 0.0f);
  const int nv = (int)std::lround(spec.vessel_density * 28.0 * (N * spec.texel_mm / 245.0) *
                                  (N * spec.texel_mm / 245.0));
  for (int i = 0; i < nv; ++i) {
    const cv::Point2d p(rng.uniform(0.0, (double)N), rng.uniform(0.0, (double)N));
    drawVessel(vessels, rng, p, rng.uniform(0.0, 2 * CV_PI), rng.uniform(0.25, 1.1) / spec.texel_mm,
               0);
  }
  cv::GaussianBlur(vessels, vessels, cv::Size(0, 0), std::max(0.6, 0.15 / spec.texel_mm));
  cv::min(vessels, 1.0, vessels);

  TissueTexture out;
  out.size = N;
  out.texels.resize((size_t)N * N);
  const double var = spec.color_variation;
  for (int y = 0; y < N; ++y) {
    const float *b = bright[y], *h = hue[y], *g = grain[y], *w = wet[y], *sp = sparkle[y],
                *v = vessels[y];
    uint32_t *o = &out.texels[(size_t)y * N];
    for (int x = 0; x < N; ++x) {
      const double L = 1.0 + var * (0.9 * b[x] + 0.15 * g[x]);
      const double hv = var * h[x];
      double R = spec.albedo[0] * L * (1.0 + 0.25 * hv);
      double G = spec.albedo[1] * L * (1.0 - 0.45 * hv);
      double B = spec.albedo[2] * L * (1.0 - 0.15 * hv);
      // Vessels: darker, bluish-purple red (deoxygenated blood under the serosa).
      const double vv = v[x];
      R *= 1.0 - 0.45 * vv;
      G *= 1.0 - 0.75 * vv;
      B *= 1.0 - 0.35 * vv;
      // Wet patches give strong highlights, the rest a weak sheen; sparkle breaks them up.
      const double wetmask = std::clamp((w[x] + (spec.wetness - 0.5) * 0.8) * 3.0 + 0.5, 0.0, 1.0);
      const double spk = std::clamp((sp[x] - 0.35) / 0.3, 0.0, 1.0);
      const double gloss = std::clamp(0.08 + 0.45 * wetmask + 0.47 * wetmask * spk, 0.0, 1.0);
      auto q = [](double c) { return (uint32_t)std::clamp((int)std::lround(c * 255.0), 0, 255); };
      o[x] = q(B) | (q(G) << 8) | (q(R) << 16) | (q(gloss) << 24);
    }
  }
  return out;
}

cv::Mat1f makeBraidTexture(const ArmSpec &spec, uint64_t seed, int size) {
  // Two families of helical strands crossing at +-45 degrees in (along, around) texture space,
  // with a little fibre noise. The (s, angle) parametrisation makes it stretch on the outside
  // of a bend and compress on the inside, like a real sleeve.
  cv::RNG rng(seed * 0xD1B54A32D192ED03ull + 777);
  cv::Mat1f noise(size, size);
  rng.fill(noise, cv::RNG::UNIFORM, -1.0, 1.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 0.8, 0.8, cv::BORDER_REFLECT);
  cv::Mat1f t(size, size);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double u = (y + 0.5) / size, v = (x + 0.5) / size;
      const double a = 0.5 + 0.5 * std::cos(2 * CV_PI * (u + v));
      const double b = 0.5 + 0.5 * std::cos(2 * CV_PI * (u - v));
      // Over-under weave: which family is on top alternates by cell.
      const bool top = ((int)std::floor(2 * (u + v)) + (int)std::floor(2 * (u - v) + 4)) % 2;
      const double strand = top ? std::max(a, 0.6 * b) : std::max(b, 0.6 * a);
      t(y, x) =
          (float)(1.0 - spec.braid_contrast * (1.0 - std::pow(strand, 0.7)) + 0.05 * noise(y, x));
    }
  return t;
}

} // namespace sf::synth
