#include "svm/patch_features.h"

#include <array>
#include <cmath>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace sf {

namespace {

// Rotation-invariant uniform LBP ("riu2", Ojala et al. 2002): the number of set bits for
// patterns with at most two 0/1 transitions around the circle, 9 for all others.
std::array<unsigned char, 256> makeRiu2Table() {
  std::array<unsigned char, 256> t{};
  for (int code = 0; code < 256; ++code) {
    int transitions = 0, ones = 0;
    for (int k = 0; k < 8; ++k) {
      const int a = (code >> k) & 1, b = (code >> ((k + 1) & 7)) & 1;
      transitions += a != b;
      ones += a;
    }
    t[code] = static_cast<unsigned char>(transitions <= 2 ? ones : 9);
  }
  return t;
}

const std::array<unsigned char, 256> kRiu2 = makeRiu2Table();

// Thresholds on L (0..255 as OpenCV's 8-bit Lab stores it) and on the gradient magnitude.
constexpr int kLbpTolerance = 2; // neighbour counts as brighter only beyond sensor noise
constexpr float kBright = 0.9f, kDark = 0.12f;
constexpr float kGradLow = 0.04f, kGradHigh = 0.12f; // per sample step, L in 0..1
constexpr float kGreen = -0.12f;                     // a* below this: green (ring bands)

} // namespace

void PatchFeatureConfig::validate() const {
  if (patch_size < 8 || patch_size > 256)
    throw std::invalid_argument("patch size must be 8..256 px (got " + std::to_string(patch_size) +
                                ")");
  if (sample_step < 1 || sample_step > 8)
    throw std::invalid_argument("sample step must be 1..8 px (got " + std::to_string(sample_step) +
                                ")");
  if (samplesPerSide() < 5)
    throw std::invalid_argument("patch size / sample step leaves fewer than 5 samples per side "
                                "(texture features need at least 5)");
}

const std::vector<std::string> &patchFeatureNames() {
  static const std::vector<std::string> names = {"L_mean",
                                                 "a_mean",
                                                 "b_mean",
                                                 "L_std",
                                                 "a_std",
                                                 "b_std",
                                                 "corr_La",
                                                 "corr_Lb",
                                                 "corr_ab",
                                                 "chroma_mean",
                                                 "bright_fraction",
                                                 "dark_fraction",
                                                 "green_fraction",
                                                 "L_range",
                                                 "grad_mean",
                                                 "grad_std",
                                                 "grad_coherence",
                                                 "grad_low_fraction",
                                                 "grad_high_fraction",
                                                 "laplacian_mean",
                                                 "lbp0",
                                                 "lbp1",
                                                 "lbp2",
                                                 "lbp3",
                                                 "lbp4",
                                                 "lbp5",
                                                 "lbp6",
                                                 "lbp7",
                                                 "lbp8",
                                                 "lbp_nonuniform"};
  return names;
}

PatchGrid PatchGrid::centred(int width, int height, int patch_size, int stride) {
  PatchGrid g;
  g.patch_size = patch_size;
  g.stride = stride;
  if (patch_size <= 0 || stride <= 0 || width < patch_size || height < patch_size)
    return g;
  g.cols = (width - patch_size) / stride + 1;
  g.rows = (height - patch_size) / stride + 1;
  // Centre the covered area so the uncovered margin is split between both sides.
  g.origin_x = (width - ((g.cols - 1) * stride + patch_size)) / 2;
  g.origin_y = (height - ((g.rows - 1) * stride + patch_size)) / 2;
  return g;
}

PatchFeatureExtractor::PatchFeatureExtractor(const PatchFeatureConfig &cfg) : cfg_(cfg) {
  cfg_.validate();
}

namespace {

// sRGB -> CIE Lab (OpenCV's 8-bit encoding) for colours quantised to 6 bits per channel: one
// table lookup per sample instead of a full conversion (cvtColor on the samples of a 1080p
// frame costs more than the rest of the features together). Built once with cvtColor itself.
constexpr int kLutBits = 6;
const std::vector<uint32_t> &labLut() {
  static const std::vector<uint32_t> lut = [] {
    const int n = 1 << kLutBits, q = 8 - kLutBits;
    cv::Mat bgr(n * n, n, CV_8UC3), lab;
    for (int r = 0; r < n; ++r)
      for (int g = 0; g < n; ++g)
        for (int b = 0; b < n; ++b) {
          cv::Vec3b &px = bgr.at<cv::Vec3b>(r * n + g, b);
          // Bin centre.
          px = cv::Vec3b(uchar((b << q) + (1 << (q - 1))), uchar((g << q) + (1 << (q - 1))),
                         uchar((r << q) + (1 << (q - 1))));
        }
    cv::cvtColor(bgr, lab, cv::COLOR_BGR2Lab);
    std::vector<uint32_t> t(size_t(n) * n * n);
    for (int r = 0; r < n; ++r)
      for (int g = 0; g < n; ++g)
        for (int b = 0; b < n; ++b) {
          const cv::Vec3b v = lab.at<cv::Vec3b>(r * n + g, b);
          t[(size_t(r) << (2 * kLutBits)) | (g << kLutBits) | b] =
              uint32_t(v[0]) | (uint32_t(v[1]) << 8) | (uint32_t(v[2]) << 16);
        }
    return t;
  }();
  return lut;
}

} // namespace

void PatchFeatureExtractor::gatherAndConvert(const cv::Mat &image, const PixelLayout &layout,
                                             const std::vector<cv::Point> &tl) {
  const int n = cfg_.samplesPerSide(), s = cfg_.sample_step, P = cfg_.patch_size;
  const int N = static_cast<int>(tl.size());
  const uint32_t *lut = labLut().data();
  constexpr int q = 8 - kLutBits;
  // One n x n block of Lab samples per patch, stacked vertically.
  mosaic_lab_.create(N * n, n, CV_8UC3);
  const int ch = layout.channels;
  for (int i = 0; i < N; ++i) {
    const cv::Point p = tl[i];
    if (p.x < 0 || p.y < 0 || p.x + P > image.cols || p.y + P > image.rows)
      throw std::out_of_range("patch outside the image");
    for (int ky = 0; ky < n; ++ky) {
      const unsigned char *src = image.ptr<unsigned char>(p.y + ky * s) + p.x * ch;
      unsigned char *dst = mosaic_lab_.ptr<unsigned char>(i * n + ky);
      for (int kx = 0; kx < n; ++kx, src += s * ch, dst += 3) {
        const uint32_t v =
            lut[(uint32_t(src[layout.r] >> q) << (2 * kLutBits)) |
                (uint32_t(src[layout.g] >> q) << kLutBits) | uint32_t(src[layout.b] >> q)];
        dst[0] = uchar(v), dst[1] = uchar(v >> 8), dst[2] = uchar(v >> 16);
      }
    }
  }
}

void PatchFeatureExtractor::compute(const cv::Mat &image, const PixelLayout &layout,
                                    const std::vector<cv::Point> &tl, cv::Mat &out) {
  if (image.empty() || image.depth() != CV_8U || image.channels() != layout.channels ||
      (layout.channels != 3 && layout.channels != 4))
    throw std::invalid_argument("patch features need an 8-bit 3- or 4-channel colour image");
  const int N = static_cast<int>(tl.size());
  out.create(N, kPatchFeatureCount, CV_32F);
  if (N == 0)
    return;
  gatherAndConvert(image, layout, tl);

  const int n = cfg_.samplesPerSide();
  const float inv_all = 1.0f / float(n * n);
  const float inv_in = 1.0f / float((n - 2) * (n - 2));
  // Integer accumulation over the 8-bit Lab samples (exact, and fast); scaled at the end so that
  // L is in 0..1 and a, b in about -1..1.
  constexpr int kBrightL = int(kBright * 255), kDarkL = int(kDark * 255);
  constexpr int kGreenA = 128 + int(kGreen * 128);
  constexpr int kGradLowI = int(kGradLow * 2 * 255), kGradHighI = int(kGradHigh * 2 * 255);
  for (int i = 0; i < N; ++i) {
    const cv::Mat blk = mosaic_lab_.rowRange(i * n, (i + 1) * n);
    int sL = 0, sa = 0, sb = 0, sLL = 0, saa = 0, sbb = 0, sLa = 0, sLb = 0, sab = 0;
    int chroma = 0, bright = 0, dark = 0, green = 0, Lmin = 255, Lmax = 0;
    for (int y = 0; y < n; ++y) {
      const unsigned char *row = blk.ptr<unsigned char>(y);
      for (int x = 0; x < n; ++x) {
        const int L = row[3 * x], a = row[3 * x + 1] - 128, b = row[3 * x + 2] - 128;
        sL += L, sa += a, sb += b;
        sLL += L * L, saa += a * a, sbb += b * b;
        sLa += L * a, sLb += L * b, sab += a * b;
        chroma += std::abs(a) + std::abs(b);
        bright += L > kBrightL;
        dark += L < kDarkL;
        green += a + 128 < kGreenA;
        Lmin = std::min(Lmin, L);
        Lmax = std::max(Lmax, L);
      }
    }
    float *f = out.ptr<float>(i);
    const double kL = 1.0 / 255.0, kC = 1.0 / 128.0;
    const double mL = sL * inv_all * kL, ma = sa * inv_all * kC, mb = sb * inv_all * kC;
    const double vL = std::max(0.0, sLL * inv_all * kL * kL - mL * mL);
    const double va = std::max(0.0, saa * inv_all * kC * kC - ma * ma);
    const double vb = std::max(0.0, sbb * inv_all * kC * kC - mb * mb);
    const double eps = 1e-6;
    f[0] = float(mL), f[1] = float(ma), f[2] = float(mb);
    f[3] = float(std::sqrt(vL)), f[4] = float(std::sqrt(va)), f[5] = float(std::sqrt(vb));
    f[6] = float((sLa * inv_all * kL * kC - mL * ma) / std::sqrt(vL * va + eps));
    f[7] = float((sLb * inv_all * kL * kC - mL * mb) / std::sqrt(vL * vb + eps));
    f[8] = float((sab * inv_all * kC * kC - ma * mb) / std::sqrt(va * vb + eps));
    f[9] = float(chroma * inv_all * kC);
    f[10] = bright * inv_all, f[11] = dark * inv_all, f[12] = green * inv_all;
    f[13] = float((Lmax - Lmin) * kL);

    // Texture on the interior samples (each has all 8 neighbours inside the patch). Gradient
    // magnitude as |gx| + |gy| (no square root per sample).
    int sg = 0, sgg = 0, jxx = 0, jyy = 0, jxy = 0, lap = 0, glow = 0, ghigh = 0;
    int lbp[10] = {0};
    for (int y = 1; y < n - 1; ++y) {
      const unsigned char *up = blk.ptr<unsigned char>(y - 1);
      const unsigned char *mid = blk.ptr<unsigned char>(y);
      const unsigned char *dn = blk.ptr<unsigned char>(y + 1);
      for (int x = 1; x < n - 1; ++x) {
        const int c = mid[3 * x];
        const int l = mid[3 * (x - 1)], r = mid[3 * (x + 1)], u = up[3 * x], d = dn[3 * x];
        const int gx = r - l, gy = d - u;
        const int g = std::abs(gx) + std::abs(gy);
        sg += g, sgg += g * g;
        jxx += gx * gx, jyy += gy * gy, jxy += gx * gy;
        glow += g > kGradLowI;
        ghigh += g > kGradHighI;
        lap += std::abs(4 * c - l - r - u - d);
        const int t = c + kLbpTolerance;
        const int code = (up[3 * (x - 1)] > t) | ((u > t) << 1) | ((up[3 * (x + 1)] > t) << 2) |
                         ((r > t) << 3) | ((dn[3 * (x + 1)] > t) << 4) | ((d > t) << 5) |
                         ((dn[3 * (x - 1)] > t) << 6) | ((l > t) << 7);
        ++lbp[kRiu2[code]];
      }
    }
    const double kG = 0.5 / 255.0; // central difference per sample step, L in 0..1
    const double gm = sg * inv_in * kG;
    f[14] = float(gm);
    f[15] = float(std::sqrt(std::max(0.0, sgg * inv_in * kG * kG - gm * gm)));
    const double jd = double(jxx) - jyy;
    f[16] = float(std::sqrt(jd * jd + 4.0 * double(jxy) * jxy) / (double(jxx) + jyy + 1e-6));
    f[17] = glow * inv_in, f[18] = ghigh * inv_in;
    f[19] = float(lap * inv_in * kL);
    for (int k = 0; k < 10; ++k)
      f[20 + k] = lbp[k] * inv_in;
  }
}

void PatchFeatureExtractor::computeGrid(const cv::Mat &image, const PixelLayout &layout,
                                        const PatchGrid &grid, cv::Mat &out) {
  grid_tl_.clear();
  grid_tl_.reserve(grid.count());
  for (int r = 0; r < grid.rows; ++r)
    for (int c = 0; c < grid.cols; ++c)
      grid_tl_.push_back(grid.rect(r, c).tl());
  compute(image, layout, grid_tl_, out);
}

} // namespace sf
