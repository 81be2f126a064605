// Statistical efficiency of the sub-pixel edge locator (subpixel_edges.cpp) against the
// Cramer-Rao bound, on straight anti-aliased steps in greenness with the benchmark's sensor noise.
//   meson test -C build --benchmark --suite ring ring_bench_edge_efficiency
//   (or build/tests/ring/bench_edge_efficiency [reps])
// Why: far, dark bands dominate the half-arc figure of bench_ringdetect, and their error grows
// with the sensor noise (docs/ringdetect.md, "Eleventh session"). This program says how much of
// that is the locator's own doing: the variance of the edge offset that a fit sees, per point,
// against the smallest variance any unbiased estimator can reach from the same pixels.
//
// The image: a vertical step between greenness levels 10 and 10 + C, each pixel the exact
// coverage of the step (src/synth renders band edges anti-aliased the same way) optionally
// blurred by a Gaussian PSF, plus white noise of sigma sqrt(6) x 2 DN (2G - R - B of three
// channels with 2 DN each). The detector's own path: Gaussian sigma 0.8 px, then
// subpixelEdgesAlongEllipse along a circle of radius 1e5 px (straight over the 360 rows used),
// so the plateau shifts are smoothed exactly as in the detector.
//
// "Effective sd per point" = sd of the mean offset over the n points x sqrt(n): what a fit of a
// low-order model sees (averaging the shifts along the edge does not change it, because a fit's
// sensitivity varies slowly along the edge too). The bounds are per row of pixels: known levels;
// unknown levels (the flat rule's model); and unknown sloped plateaus over the locator's +-3 px
// window (the plateau-line rule's model).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "ring/subpixel_edges.h"

using namespace sf::ring;

namespace {

double Phi(double z) {
  return 0.5 * std::erfc(-z / std::sqrt(2.0));
}

// Mean over pixel [j, j+1) of a step at x0 blurred by a Gaussian of sigma s (s = 0: the exact
// coverage of a hard step).
double pixelValue(int j, double x0, double s) {
  if (s <= 0)
    return std::clamp(j + 1 - x0, 0.0, 1.0);
  const int n = 64;
  double a = 0;
  for (int k = 0; k < n; ++k)
    a += Phi((j + (k + 0.5) / n - x0) / s);
  return a / n;
}

struct Bounds {
  double known, flat, sloped; // sd per row (px)
};

// Fisher information of one row of W pixels for x0 and the nuisance parameters of each model.
Bounds cramerRao(double C, double psf, double x0, int W, double noise) {
  std::vector<double> d(W), p(W);
  for (int j = 0; j < W; ++j) {
    p[j] = pixelValue(j, x0, psf);
    d[j] = C * (pixelValue(j, x0 + 1e-4, psf) - pixelValue(j, x0 - 1e-4, psf)) / 2e-4;
  }
  Bounds b{};
  double fi = 0;
  cv::Matx33d F3 = cv::Matx33d::zeros();
  cv::Mat F5 = cv::Mat::zeros(5, 5, CV_64F);
  for (int j = 0; j < W; ++j) {
    fi += d[j] * d[j];
    const cv::Vec3d g3(d[j], 1 - p[j], p[j]);
    F3 += g3 * g3.t();
    const double u = j + 0.5 - x0;
    if (std::abs(u) > 3.0)
      continue;
    const double g5[5] = {d[j], 1 - p[j], p[j], (1 - p[j]) * u, p[j] * u};
    for (int r = 0; r < 5; ++r)
      for (int c = 0; c < 5; ++c)
        F5.at<double>(r, c) += g5[r] * g5[c];
  }
  const double n2 = noise * noise;
  b.known = std::sqrt(n2 / fi);
  b.flat = std::sqrt(n2 * F3.inv()(0, 0));
  b.sloped = std::sqrt(n2 * cv::Mat(F5.inv()).at<double>(0, 0));
  return b;
}

struct Measured {
  double bias = 0, phase_spread = 0, per_point = 0, effective = 0;
};

constexpr int kPhases = 8; // sub-pixel positions of the step, one image in turn each

double stepPosition(int phase) {
  return 30.1 + static_cast<double>(phase) / kPhases;
}

Measured measure(double C, double psf, const EdgeSearchParams &P, int reps, double noise,
                 unsigned seed) {
  const int W = 64, H = 400;
  const double R = 1e5;
  std::mt19937 rng(seed);
  std::normal_distribution<double> nd(0, noise);
  cv::Mat G(H, W, CV_32F), Gb;
  // Per phase: the images' mean offsets x sqrt(n), and the per-point offsets' sums.
  std::vector<double> scaled[kPhases];
  double psum[kPhases] = {0}, psum2[kPhases] = {0};
  long pcount[kPhases] = {0};
  std::vector<cv::Point2d> pts;
  for (int r = 0; r < reps; ++r) {
    const int ph = r % kPhases;
    const double x0 = stepPosition(ph);
    for (int j = 0; j < W; ++j) {
      const float v = static_cast<float>(10 + C * pixelValue(j, x0, psf));
      for (int y = 0; y < H; ++y)
        G.at<float>(y, j) = v + static_cast<float>(nd(rng));
    }
    cv::GaussianBlur(G, Gb, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
    // A circle whose rightmost arc runs down the step, started 0.4 px off it.
    const Ellipse e{x0 + 0.4 - R, H / 2.0, R, R, 0.0};
    pts.clear();
    const double half = 180.0 / R;
    subpixelEdgesAlongEllipse(Gb, {0, 0}, e, -half, half, nullptr, P, pts);
    if (pts.empty())
      continue;
    double m = 0;
    for (const auto &q : pts) {
      const double off = q.x - x0;
      m += off;
      psum[ph] += off;
      psum2[ph] += off * off;
      ++pcount[ph];
    }
    scaled[ph].push_back(m / std::sqrt(static_cast<double>(pts.size())));
  }
  // Noise only: variances within each phase (the phase-dependent bias is reported apart).
  Measured out;
  double within = 0, within_pp = 0, bmin = 1e9, bmax = -1e9, btot = 0;
  int dof = 0, used = 0;
  long npts = 0;
  for (int ph = 0; ph < kPhases; ++ph) {
    if (scaled[ph].size() < 2 || pcount[ph] < 2)
      continue;
    const double pm = psum[ph] / pcount[ph];
    bmin = std::min(bmin, pm);
    bmax = std::max(bmax, pm);
    btot += pm;
    ++used;
    within_pp += psum2[ph] - pcount[ph] * pm * pm;
    npts += pcount[ph] - 1;
    double mm = 0;
    for (double v : scaled[ph])
      mm += v;
    mm /= scaled[ph].size();
    for (double v : scaled[ph])
      within += (v - mm) * (v - mm);
    dof += static_cast<int>(scaled[ph].size()) - 1;
  }
  if (used == 0 || dof == 0 || npts == 0)
    return out;
  out.bias = btot / used;
  out.phase_spread = bmax - bmin;
  out.per_point = std::sqrt(std::max(0.0, within_pp / npts));
  out.effective = std::sqrt(within / dof);
  return out;
}

} // namespace

int main(int argc, char **argv) {
  const int reps = argc > 1 ? std::max(16, std::atoi(argv[1])) : 400;
  const double noise = std::sqrt(6.0) * 2.0;
  std::printf("Sub-pixel edge locator against the Cramer-Rao bound: straight anti-aliased step, "
              "greenness noise %.2f (2 DN per channel), %d images of 360 points per case\n\n",
              noise, reps);
  std::printf("| contrast (greenness) | PSF sigma (px) | bound per row: levels known / unknown / "
              "sloped +-3 px (px) | rule | mean bias (px) | bias spread over phases (px) | sd per "
              "point (px) | effective sd per point (px) | efficiency |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  for (double psf : {0.0, 0.5})
    for (double C : {15.0, 20.0, 30.0, 60.0}) {
      // The bound as the measured variances are: the mean of its variance over the phases.
      Bounds b{};
      for (int ph = 0; ph < kPhases; ++ph) {
        const Bounds q = cramerRao(C, psf, stepPosition(ph), 64, noise);
        b.known += q.known * q.known / kPhases;
        b.flat += q.flat * q.flat / kPhases;
        b.sloped += q.sloped * q.sloped / kPhases;
      }
      b = {std::sqrt(b.known), std::sqrt(b.flat), std::sqrt(b.sloped)};
      struct Rule {
        const char *name;
        bool sloped;
        int smoothing;
        bool proportional;
      } rules[] = {{"flat levels 2 px off", false, 12, false},
                   {"plateau lines, per point", true, 0, false},
                   {"plateau lines, shifts averaged +-12 (default)", true, 12, false},
                   {"one shading factor, shifts averaged +-12", true, 12, true}};
      for (const Rule &rule : rules) {
        EdgeSearchParams P;
        P.sloped_plateaus = rule.sloped;
        P.shift_smoothing = rule.smoothing;
        P.proportional_shading = rule.proportional;
        const Measured m = measure(C, psf, P, reps, noise, 7);
        const double ve = m.effective * m.effective;
        std::printf(
            "| %.0f | %.1f | %.3f / %.3f / %.3f | %s | %+.3f | %.3f | %.3f | %.3f | %.2f |\n", C,
            psf, b.known, b.flat, b.sloped, rule.name, m.bias, m.phase_spread, m.per_point,
            m.effective, ve > 0 ? b.flat * b.flat / ve : 0.0);
      }
    }
  std::printf(
      "\nEfficiency = (bound with unknown levels)^2 / effective variance (1 = the bound). Noise "
      "only: variances are taken within each of the %d sub-pixel phases, whose bias is given "
      "apart. The plateau-line rule removes the shading bias of sloped plateaus "
      "(test_subpixel_edges) at the price of the extra variance shown; averaging its shifts "
      "along the edge lowers the per-point sd but not the effective one. The sloped bound is "
      "what a locator that estimated both plateau slopes per row without bias could reach at "
      "best; the rule does better because its shift is a first-order correction, not an "
      "estimate of the slopes.\n",
      kPhases);
  return 0;
}
