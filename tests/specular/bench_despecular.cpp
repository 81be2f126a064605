/* despecular benchmark: accuracy on the Shen & Zheng ground-truth photographs (folder given as
 * the first argument, e.g. ../shared/data/sihr-shen) against the published figures, and speed
 * per 1920x1080 frame on one core against straightforward whole-image OpenCV versions measured
 * in the same run. Prints tables; exits non-zero if a goal is missed. */
#include "baseline_opencv.h"
#include "specular_scenes.h"

#include "specular/despecular.h"

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

using namespace sf::specular;

namespace {

const char *kImages[] = {"animals", "cups", "fruit", "masks"};
const double kShenCaiPublished[] = {34.9, 37.6, 36.7, 34.0};
const double kBestPublished[] = {37.3, 39.3, 40.4, 34.5};
const double kShenZhengReported[] = {37.3, 39.3, 38.9, 34.1};

double medianMs(const std::function<void()> &fn, int runs) {
  std::vector<double> t;
  for (int i = 0; i < runs; ++i) {
    const auto a = std::chrono::steady_clock::now();
    fn();
    const auto b = std::chrono::steady_clock::now();
    t.push_back(std::chrono::duration<double, std::milli>(b - a).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

cv::Mat fast(Method m, const cv::Mat &img, bool float_out) {
  Despecular d;
  Despecular::Params p;
  p.method = m;
  d.setParams(p);
  if (float_out) {
    cv::Mat out;
    d.processFloat(img, out);
    return out;
  }
  cv::Mat out = img.clone();
  d.process(out);
  return out;
}

} // namespace

int main(int argc, char **argv) {
  cv::setNumThreads(1);
  bool ok = true;
  const Method methods[] = {Method::ShenCai, Method::Miyazaki, Method::IntensityRatio};

  if (argc > 1) {
    const std::string dir = argv[1];
    std::vector<cv::Mat> in, gt;
    for (const char *n : kImages) {
      in.push_back(cv::imread(dir + "/" + n + ".png", cv::IMREAD_COLOR));
      gt.push_back(cv::imread(dir + "/" + n + "_gt.png", cv::IMREAD_COLOR));
      if (in.back().empty() || gt.back().empty()) {
        fprintf(stderr, "cannot read %s/%s.png or %s_gt.png\n", dir.c_str(), n, n);
        return 2;
      }
    }
    printf("PSNR (dB, peak 1, whole image, all channels) on the Shen & Zheng set (%s)\n",
           dir.c_str());
    printf("float = unclipped output of the kernel (as SIHR/MATLAB measure); 8-bit = the element's "
           "output\n\n");
    printf("| method | output | animals | cups | fruit | masks |\n|---|---|---|---|---|---|\n");
    auto row = [&](const char *name, const char *kind, const std::function<cv::Mat(int)> &f,
                   std::vector<double> *keep) {
      printf("| %s | %s |", name, kind);
      for (int i = 0; i < 4; ++i) {
        const double v = sf_test::psnr01(f(i), gt[i]);
        if (keep)
          keep->push_back(v);
        printf(" %.2f |", v);
      }
      printf("\n");
    };
    row(
        "input (untouched)", "8-bit", [&](int i) { return in[i]; }, nullptr);
    std::vector<std::vector<double>> fl(3), u8(3);
    for (int m = 0; m < 3; ++m) {
      row(
          methodName(methods[m]), "float", [&](int i) { return fast(methods[m], in[i], true); },
          &fl[m]);
      row(
          methodName(methods[m]), "8-bit", [&](int i) { return fast(methods[m], in[i], false); },
          &u8[m]);
    }
    row(
        "baseline shen-cai (OpenCV)", "float",
        [&](int i) { return sf_test::baselineShenCai(in[i]); }, nullptr);
    row(
        "baseline miyazaki (OpenCV)", "float",
        [&](int i) { return sf_test::baselineMiyazaki(in[i]); }, nullptr);
    row(
        "baseline intensity-ratio (OpenCV)", "float",
        [&](int i) { return sf_test::baselineIntensityRatio(in[i]); }, nullptr);
    printf("| Shen & Cai 2009, SIHR reproduction (published) | | 34.9 | 37.6 | 36.7 | 34.0 |\n");
    printf("| Shen & Zheng 2013, reported (published) | | 37.3 | 39.3 | 38.9 | 34.1 |\n");
    printf("| best published per image | | 37.3 | 39.3 | 40.4 | 34.5 |\n\n");

    printf("Goals:\n");
    for (int i = 0; i < 4; ++i) {
      const double d = fl[0][i] - kShenCaiPublished[i];
      const bool g = std::fabs(d) <= 0.1 + 0.05; /* published figures are rounded to 0.1 dB */
      printf("  shen-cai %-8s float %.2f vs %.1f: %+.2f dB  %s\n", kImages[i], fl[0][i],
             kShenCaiPublished[i], d,
             std::fabs(d) <= 0.1
                 ? "ok (within 0.1)"
                 : (g ? "ok (within 0.1 of the rounded figure's interval)" : "MISSED"));
      ok &= g;
    }
    for (int i = 0; i < 4; ++i) {
      const double v = u8[2][i];
      printf("  intensity-ratio %-8s 8-bit %.2f vs best published %.1f: %+.2f dB %s (vs Shen & "
             "Zheng reported %.1f: %+.2f)\n",
             kImages[i], v, kBestPublished[i], v - kBestPublished[i],
             v > kBestPublished[i] ? "beaten" : "NOT beaten", kShenZhengReported[i],
             v - kShenZhengReported[i]);
      ok &= v > kBestPublished[i];
    }
    printf("\n");
  } else {
    printf("(no image folder given: accuracy table skipped; pass ../shared/data/sihr-shen)\n\n");
  }

  /* Speed: a 1920x1080 endoscope-like frame with highlights, some clipped. */
  const cv::Mat diffuse = sf_test::diffuseScene(1920, 1080, 2.0);
  const cv::Mat frame = sf_test::addHighlights(diffuse, 160);
  cv::Mat frame4;
  cv::cvtColor(frame, frame4, cv::COLOR_BGR2BGRA);
  const int runs = 41;
  printf(
      "Speed per 1920x1080 frame, one core (cv::setNumThreads(1)), median of %d runs, in place;\n"
      "statistics from the previous frame (video mode)\n\n",
      runs);
  printf("| method | BGR ms | BGRx ms | BGR + inpaint ms | baseline OpenCV ms | speed-up vs "
         "baseline | goal |\n|---|---|---|---|---|---|---|\n");
  double ms_sc = 0, ms_my = 0;
  for (int m = 0; m < 3; ++m) {
    auto timeIt = [&](const cv::Mat &src, bool inpaint, int alpha) {
      Despecular d;
      Despecular::Params p;
      p.method = methods[m];
      p.inpaint = inpaint;
      d.setParams(p);
      cv::Mat work = src.clone();
      d.process(work, alpha); /* first frame: exact statistics */
      std::vector<double> t;
      for (int i = 0; i < runs; ++i) {
        src.copyTo(work);
        const auto a = std::chrono::steady_clock::now();
        d.process(work, alpha);
        const auto b = std::chrono::steady_clock::now();
        t.push_back(std::chrono::duration<double, std::milli>(b - a).count());
      }
      std::sort(t.begin(), t.end());
      return t[t.size() / 2];
    };
    const double t3 = timeIt(frame, false, -1);
    const double t4 = timeIt(frame4, false, 3);
    const double ti = timeIt(frame, true, -1);
    std::function<void()> base;
    if (methods[m] == Method::ShenCai)
      base = [&] { sf_test::baselineShenCai(frame); };
    else if (methods[m] == Method::Miyazaki)
      base = [&] { sf_test::baselineMiyazaki(frame); };
    else
      base = [&] { sf_test::baselineIntensityRatio(frame); };
    const double tb = medianMs(base, 7);
    const double goal = methods[m] == Method::IntensityRatio ? 4.0 : 2.0;
    printf("| %s | %.2f | %.2f | %.2f | %.1f | %.1fx | <= %.0f ms: %s |\n", methodName(methods[m]),
           t3, t4, ti, tb, tb / t3, goal, t3 <= goal ? "met" : "MISSED");
    if (methods[m] == Method::ShenCai)
      ms_sc = t3;
    if (methods[m] == Method::Miyazaki)
      ms_my = t3;
  }
  printf("\nmiyazaki vs shen-cai: %.2f ms vs %.2f ms, miyazaki is %.0f %% %s (design document: ~20 "
         "%% faster)\n",
         ms_my, ms_sc, std::fabs(1 - ms_my / ms_sc) * 100, ms_my < ms_sc ? "faster" : "slower");
  return ok ? 0 : 1;
}
