/* hdrmerge benchmark: ms per 1920x1080 output on one core for the hsv and fusion methods and
 * cv::MergeMertens on the same pair in the same run; MEF-SSIM and clipped-pixel fractions on
 * synthetic exposure pairs. Run: meson test -C build --benchmark --suite hdr --verbose
 * (or build/tests/hdr/bench_hdrmerge directly). */
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "exposure_pairs.h"
#include "hdr/hdr_merge.h"
#include "mef_ssim.h"
#include "ring/ring_detector.h"
#include "synth/scene_renderer.h"

using sf::hdr::HdrMerger;
using sf::hdr::MergeParams;
using sf::hdr::Method;

namespace {

double wallMs() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/* CPU time of this thread: the cost on one core, not inflated by other processes competing
 * for the machine's cores (wall time is printed too). */
double cpuMs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

struct Timing {
  double cpu_best, cpu_median, wall_median;
};

template <typename F> Timing timeIt(F &&f, int reps) {
  std::vector<double> c, w;
  f(); /* warm-up: allocations, LUTs */
  for (int i = 0; i < reps; ++i) {
    const double w0 = wallMs(), c0 = cpuMs();
    f();
    c.push_back(cpuMs() - c0);
    w.push_back(wallMs() - w0);
  }
  std::sort(c.begin(), c.end());
  std::sort(w.begin(), w.end());
  return {c.front(), c[c.size() / 2], w[w.size() / 2]};
}

cv::Mat mertens(const cv::Mat &l, const cv::Mat &s) {
  static cv::Ptr<cv::MergeMertens> m = cv::createMergeMertens();
  cv::Mat f, out;
  m->process(std::vector<cv::Mat>{l, s}, f);
  f.convertTo(out, CV_8UC3, 255.0);
  return out;
}

/* Downstream effect: ring detection (src/ring RingDetector, default parameters, the scene's
 * camera) on the long and short exposures of a high-contrast armsynthsrc scene and on both
 * merges. The camera looks along the arm from `dist` mm at ring `aim`, the light is set so that
 * the aimed ring is well exposed at exposure 1 (the endoscope's auto exposure), and the long
 * frame is exposed 2.5x brighter than that (near arm and highlights clip), the short one
 * `ratio` times darker than the long one (far rings sink into the noise). */
void ringDetectionEffect(HdrMerger &merger, const MergeParams &hsv, const MergeParams &fusion) {
  const int W = 1920, H = 1080;
  const double long_exposure = 2.5, ratio = 6.0;
  sf::synth::SceneRenderer ren;
  sf::synth::RenderedFrame fl, fs;
  sf::synth::RenderOptions ro;
  ro.mask = false;
  struct Count {
    int found = 0, unmatched = 0, detections = 0;
  };
  Count cnt[4];
  const char *names[4] = {"long exposure", "short exposure", "hsv", "fusion"};
  int truth_rings = 0, scenes = 0;
  double over_long = 0;
  cv::Mat oh(H, W, CV_8UC3), of(H, W, CV_8UC3);
  std::vector<sf::ring::RingDetection> det;
  for (double dist : {40.0, 55.0, 70.0, 85.0})
    for (int k = 0; k < 4; ++k) {
      sf::synth::Scene sc;
      sc.seed = 3000 + 10 * static_cast<int>(dist) + k;
      sc.sensor.noise_sigma = 1.5;
      const double a = 0.9 * k + 0.02 * dist;
      const cv::Vec3d target(0, 4, 50.0 * (k % 3));
      const cv::Vec3d dir =
          cv::normalize(cv::Vec3d(-100 + 30 * std::sin(a), -45 + 40 * std::cos(a), -40));
      sc.camera.target = target;
      sc.camera.position = target + dist * dir;
      sc.light.intensity = std::pow(dist / sc.light.reference_distance, 2.0);
      ren.configure(sc, W, H);
      ren.setExposure(long_exposure);
      ren.render(0, 0.0, fl, ro);
      ren.setExposure(long_exposure / ratio);
      ren.render(0, 0.0, fs, ro);
      over_long += sfhdrtest::overFraction(fl.bgr);
      merger.merge(fl.bgr, fs.bgr, 0, hsv, oh);
      merger.merge(fl.bgr, fs.bgr, 0, fusion, of);
      const cv::Mat *inputs[4] = {&fl.bgr, &fs.bgr, &oh, &of};
      std::vector<const sf::synth::TruthRing *> truth;
      for (const auto &t : fl.truth.rings)
        if (t.in_view && t.visible_fraction >= 0.25)
          truth.push_back(&t);
      truth_rings += static_cast<int>(truth.size());
      ++scenes;
      for (int i = 0; i < 4; ++i) {
        sf::ring::RingDetector rd; /* default parameters: fresh per frame, no tracking */
        rd.setCamera(&ren.camera());
        sf::ring::ImageView v;
        v.layout = sf::ring::PixelLayout::BGR;
        v.width = W;
        v.height = H;
        v.plane[0] = inputs[i]->data;
        v.stride[0] = static_cast<int>(inputs[i]->step);
        rd.detect(v, det);
        cnt[i].detections += static_cast<int>(det.size());
        std::vector<bool> used(det.size(), false);
        for (const auto *t : truth) {
          int best = -1;
          double bd = 15.0; /* px between the projected true centre and the detection's */
          for (size_t j = 0; j < det.size(); ++j) {
            const double e = cv::norm(det[j].image_center - t->projected_center);
            if (!used[j] && e < bd) {
              bd = e;
              best = static_cast<int>(j);
            }
          }
          if (best >= 0) {
            used[best] = true;
            ++cnt[i].found;
          }
        }
        /* a detection near any in-view ring (also a barely visible one) is not false */
        for (size_t j = 0; j < det.size(); ++j) {
          if (used[j])
            continue;
          bool near_ring = false;
          for (const auto &t : fl.truth.rings)
            near_ring |= t.in_view && cv::norm(det[j].image_center - t.projected_center) < 15.0;
          cnt[i].unmatched += !near_ring;
        }
      }
    }
  std::printf("\nring detection downstream (src/ring RingDetector, default parameters, scene "
              "camera) on %d high-contrast armsynthsrc scenes, %dx%d: long exposure %.1f x "
              "auto exposure (%.1f %% of pixels clipped), short = long / %.0f; true rings: in "
              "view with >= 25 %% of the band visible; found = a detection within 15 px of the "
              "projected true centre; unmatched = detections near no ring in view\n\n",
              scenes, W, H, long_exposure, 100 * over_long / scenes, ratio);
  std::printf("| input | rings found / true rings | rate | unmatched detections | all "
              "detections |\n|---|---|---|---|---|\n");
  for (int i = 0; i < 4; ++i)
    std::printf("| %s | %d / %d | %.0f %% | %d | %d |\n", names[i], cnt[i].found, truth_rings,
                truth_rings ? 100.0 * cnt[i].found / truth_rings : 0.0, cnt[i].unmatched,
                cnt[i].detections);
}

} // namespace

int main(int argc, char **argv) {
  const bool ring_only = argc > 1 && std::string(argv[1]) == "--ring-only";
  cv::setNumThreads(1);
  sfhdrtest::PairSpec spec;
  spec.size = cv::Size(1920, 1080);
  spec.seed = 7;
  const sfhdrtest::Pair big = sfhdrtest::makePair(spec);

  HdrMerger merger;
  MergeParams hsv, fusion, hsv_ng, fusion_ng;
  hsv.method = Method::Hsv;
  fusion.method = Method::Fusion;
  hsv_ng = hsv;
  hsv_ng.deghost = false;
  fusion_ng = fusion;
  fusion_ng.deghost = false;
  if (ring_only) { /* --ring-only: just the downstream table */
    ringDetectionEffect(merger, hsv, fusion);
    return 0;
  }
  cv::Mat out(big.long_img.size(), big.long_img.type());
  cv::Mat bgrx_l = sfhdrtest::toLayout(big.long_img, 4, 0, false);
  cv::Mat bgrx_s = sfhdrtest::toLayout(big.short_img, 4, 0, false);
  cv::Mat out4(bgrx_l.size(), bgrx_l.type());

  const int reps = 21;
  const Timing t_hsv =
      timeIt([&] { merger.merge(big.long_img, big.short_img, 0, hsv, out); }, reps);
  const Timing t_hsv_ng =
      timeIt([&] { merger.merge(big.long_img, big.short_img, 0, hsv_ng, out); }, reps);
  const Timing t_fus =
      timeIt([&] { merger.merge(big.long_img, big.short_img, 0, fusion, out); }, reps);
  const Timing t_fus_ng =
      timeIt([&] { merger.merge(big.long_img, big.short_img, 0, fusion_ng, out); }, reps);
  const Timing t_fus4 = timeIt([&] { merger.merge(bgrx_l, bgrx_s, 0, fusion, out4); }, reps);
  const Timing t_hsv4 = timeIt([&] { merger.merge(bgrx_l, bgrx_s, 0, hsv, out4); }, reps);
  const Timing t_mm = timeIt([&] { (void)mertens(big.long_img, big.short_img); }, 3);

  std::printf("hdrmerge speed, 1920x1080, one core (cv::setNumThreads(1)); thread CPU time "
              "best / median of %d runs (cv::MergeMertens: of 3), wall-clock median for "
              "reference\n\n",
              reps);
  std::printf("| method | format | CPU ms best | CPU ms median | wall ms median | goal | "
              "MergeMertens / this (CPU best) |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  auto row = [&](const char *name, const char *fmt, Timing t, const char *goal) {
    std::printf("| %s | %s | %.2f | %.2f | %.2f | %s | %.0fx |\n", name, fmt, t.cpu_best,
                t.cpu_median, t.wall_median, goal, t_mm.cpu_best / t.cpu_best);
  };
  row("hsv (deghost on, default)", "BGR", t_hsv, "<= 4 ms");
  row("hsv (deghost off)", "BGR", t_hsv_ng, "<= 4 ms");
  row("hsv (deghost on)", "BGRx", t_hsv4, "<= 4 ms");
  row("fusion (deghost on, default)", "BGR", t_fus, "<= 6 ms");
  row("fusion (deghost off)", "BGR", t_fus_ng, "<= 6 ms");
  row("fusion (deghost on)", "BGRx", t_fus4, "<= 6 ms");
  row("cv::MergeMertens (baseline)", "BGR", t_mm, "-");
  std::printf("\nratio goal: >= 50x\n");

  /* Quality on synthetic pairs (static scene). */
  std::printf("\nquality on synthetic static pairs (exposure ratio 6, noise 1.5 levels, "
              "gamma 1/2.2); MEF-SSIM (higher is better, 1 = ideal)\n\n");
  std::printf("| pair | size | long | short | hsv | fusion | MergeMertens | fusion - Mertens |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  struct Acc {
    double over = 0, under = 0;
  };
  Acc acc_l, acc_s, acc_h, acc_f, acc_m;
  double sum_f = 0, sum_m = 0, sum_h = 0;
  int npairs = 0, fusion_wins = 0;
  const unsigned seeds[] = {1, 2, 3, 4, 5};
  const double ratios[] = {4.0, 6.0, 8.0, 6.0, 12.0};
  for (int i = 0; i < 5; ++i) {
    sfhdrtest::PairSpec q;
    q.size = (i == 4) ? cv::Size(1920, 1080) : cv::Size(960, 540);
    q.seed = seeds[i];
    q.ratio = ratios[i];
    const sfhdrtest::Pair p = sfhdrtest::makePair(q);
    cv::Mat oh(p.long_img.size(), CV_8UC3), of(p.long_img.size(), CV_8UC3);
    merger.merge(p.long_img, p.short_img, 0, hsv, oh);
    merger.merge(p.long_img, p.short_img, 0, fusion, of);
    const cv::Mat om = mertens(p.long_img, p.short_img);
    const std::vector<cv::Mat> src{p.long_img, p.short_img};
    const double ql = sfhdrtest::mefSsim(src, p.long_img);
    const double qs = sfhdrtest::mefSsim(src, p.short_img);
    const double qh = sfhdrtest::mefSsim(src, oh);
    const double qf = sfhdrtest::mefSsim(src, of);
    const double qm = sfhdrtest::mefSsim(src, om);
    std::printf("| seed %u, ratio %.0f | %dx%d | %.4f | %.4f | %.4f | %.4f | %.4f | %+.4f |\n",
                q.seed, q.ratio, q.size.width, q.size.height, ql, qs, qh, qf, qm, qf - qm);
    sum_f += qf;
    sum_m += qm;
    sum_h += qh;
    fusion_wins += qf >= qm;
    ++npairs;
    auto add = [](Acc &a, const cv::Mat &m) {
      a.over += sfhdrtest::overFraction(m);
      a.under += sfhdrtest::underFraction(m);
    };
    add(acc_l, p.long_img);
    add(acc_s, p.short_img);
    add(acc_h, oh);
    add(acc_f, of);
    add(acc_m, om);
  }
  std::printf("| mean | | | | %.4f | %.4f | %.4f | %+.4f |\n", sum_h / npairs, sum_f / npairs,
              sum_m / npairs, (sum_f - sum_m) / npairs);
  std::printf("\nfusion >= MergeMertens on %d of %d pairs (goal: all)\n", fusion_wins, npairs);

  std::printf("\nclipped pixels, mean over the same pairs (over: any channel >= 254; under: "
              "all channels <= 2)\n\n");
  std::printf("| image | over-exposed | under-exposed |\n|---|---|---|\n");
  auto crow = [&](const char *n, const Acc &a) {
    std::printf("| %s | %.3f %% | %.3f %% |\n", n, 100 * a.over / npairs, 100 * a.under / npairs);
  };
  crow("long exposure", acc_l);
  crow("short exposure", acc_s);
  crow("hsv", acc_h);
  crow("fusion", acc_f);
  crow("MergeMertens", acc_m);

  ringDetectionEffect(merger, hsv, fusion);
  return 0;
}
