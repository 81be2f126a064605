#include "synth/tissue_texture.h"

#include <algorithm>
#include <cmath>
#include <list>
#include <mutex>
#include <sstream>
#include <string>

#include <opencv2/imgproc.hpp>

namespace sf::synth {

namespace {

// Smooth periodic value noise with about the given feature size (texels): a random periodic
// grid of n x n cells (n a power of two dividing size), bicubic upsampling. The texture tiles
// seamlessly, so the renderer can repeat it over any wall size.
cv::Mat1f octave(cv::RNG &rng, int size, int feature) {
  int n = 2;
  while (n * 2 <= size / std::max(1, feature) && n * 2 <= size)
    n *= 2;
  cv::Mat1f g(n, n), pad, big;
  rng.fill(g, cv::RNG::UNIFORM, -1.0, 1.0);
  cv::copyMakeBorder(g, pad, 2, 2, 2, 2, cv::BORDER_WRAP);
  const int scale = size / n;
  cv::resize(pad, big, cv::Size(pad.cols * scale, pad.rows * scale), 0, 0, cv::INTER_CUBIC);
  return big(cv::Rect(2 * scale, 2 * scale, size, size)).clone();
}

// Blur with periodic borders.
void blurWrap(cv::Mat1f &m, double sigma) {
  const int k = std::min(m.rows - 1, (int)std::ceil(3 * sigma) + 1);
  cv::Mat1f pad;
  cv::copyMakeBorder(m, pad, k, k, k, k, cv::BORDER_WRAP);
  cv::GaussianBlur(pad, pad, cv::Size(0, 0), sigma);
  pad(cv::Rect(k, k, m.cols, m.rows)).copyTo(m);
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
    // Periodic: draw the segment again shifted by the texture size where it nears an edge.
    const int N = v.cols, th = std::max(1, (int)std::round(width));
    const double m = width + 4;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if ((dx && std::min(p.x, q.x) > m && std::max(p.x, q.x) < N - m) ||
            (dy && std::min(p.y, q.y) > m && std::max(p.y, q.y) < N - m))
          continue;
        const cv::Point2d o(dx * N, dy * N);
        cv::line(v, cv::Point(cvRound((p.x + o.x) * 4), cvRound((p.y + o.y) * 4)),
                 cv::Point(cvRound((q.x + o.x) * 4), cvRound((q.y + o.y) * 4)), cv::Scalar(1.0), th,
                 cv::LINE_AA, 2);
      }
    p = q;
    p.x -= N * std::floor(p.x / N);
    p.y -= N * std::floor(p.y / N);
    width *= 0.996;
    if (depth < 3 && rng.uniform(0.0, 1.0) < 0.025)
      drawVessel(v, rng, p, dir + (rng.uniform(0, 2) ? 0.7 : -0.7), width * 0.65, depth + 1);
  }
}

} // namespace

static TissueTexture generateTissueTexture(const TissueSpec &spec, uint64_t seed);

TissueTexture makeTissueTexture(const TissueSpec &spec, uint64_t seed) {
  // Generation takes most of a second at 2048^2; elements restart and tests build the same
  // scene many times, so the last few textures are kept (keyed by everything they depend on).
  std::ostringstream key;
  key.precision(17);
  key << seed << ' ' << spec.texture_size << ' ' << spec.texel_mm << ' ' << spec.albedo << ' '
      << spec.color_variation << ' ' << spec.vessel_density << ' ' << spec.wetness;
  static std::mutex lock;
  static std::list<std::pair<std::string, TissueTexture>> cache;
  {
    std::lock_guard<std::mutex> g(lock);
    for (const auto &e : cache)
      if (e.first == key.str())
        return e.second;
  }
  TissueTexture t = generateTissueTexture(spec, seed);
  std::lock_guard<std::mutex> g(lock);
  cache.emplace_front(key.str(), t);
  if (cache.size() > 2)
    cache.pop_back();
  return t;
}

static TissueTexture generateTissueTexture(const TissueSpec &spec, uint64_t seed) {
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
  blurWrap(vessels, std::max(0.6, 0.15 / spec.texel_mm));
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
