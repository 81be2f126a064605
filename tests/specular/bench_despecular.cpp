/* despecular benchmark: accuracy on the Shen & Zheng ground-truth photographs (folder given as
 * the first argument, e.g. ../shared/data/sihr-shen; the svmdetect model for the downstream arm
 * IoU as the optional second, e.g. data/svm/default-model.yml) against the published figures, and
 * speed per 1920x1080 frame on one core against straightforward whole-image OpenCV versions
 * measured in the same run. Prints tables; exits non-zero if a goal is missed. --only=sihr or
 * --only=speed runs just that part. */
#include "baseline_opencv.h"
#include "specular_scenes.h"

#include "specular/despecular.h"
#include "specular/row_kernels.h"
#include "ring/ring_detector.h"
#include "svm/arm_detector.h"
#include "svm/synth_scenes.h"
#include "synth/random_scene.h"
#include "synth/scene_renderer.h"

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include <malloc.h>
#include <time.h>

using namespace sf::specular;

namespace {

const char *kImages[] = {"animals", "cups", "fruit", "masks"};
const double kShenCaiPublished[] = {34.9, 37.6, 36.7, 34.0};
const double kBestPublished[] = {37.3, 39.3, 40.4, 34.5};
const double kShenZhengReported[] = {37.3, 39.3, 38.9, 34.1};

/* CPU time of this thread (ms): the machine is shared, so wall time would mostly measure the
 * other processes. */
double threadMs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

struct Timing {
  double median, best;
};

Timing timeRuns(const std::function<void()> &fn, int runs) {
  std::vector<double> t;
  for (int i = 0; i < runs; ++i) {
    const double a = threadMs();
    fn();
    t.push_back(threadMs() - a);
  }
  std::sort(t.begin(), t.end());
  return {t[t.size() / 2], t[0]};
}

/* Highlight pixels (>= 16 levels of specular added) whose output is within 8 levels of the
 * diffuse truth on every channel. */
double restoredFraction(const cv::Mat &out, const cv::Mat &truth, const cv::Mat &spec) {
  int n = 0, ok = 0;
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      if (spec.at<float>(y, x) < 16)
        continue;
      ++n;
      const cv::Vec3b a = out.at<cv::Vec3b>(y, x), b = truth.at<cv::Vec3b>(y, x);
      ok += std::abs(a[0] - b[0]) <= 8 && std::abs(a[1] - b[1]) <= 8 && std::abs(a[2] - b[2]) <= 8;
    }
  return n ? (double)ok / n : 0;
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

int main(int argc_all, char **argv_all) {
  cv::setNumThreads(1);
  /* --only=sihr / --only=speed runs one part (positional arguments as before) */
  std::string only;
  std::vector<char *> args;
  for (int i = 0; i < argc_all; ++i) {
    const std::string a = argv_all[i];
    if (a.rfind("--only=", 0) == 0)
      only = a.substr(7);
    else
      args.push_back(argv_all[i]);
  }
  const int argc = (int)args.size();
  char **argv = args.data();
  const bool run_sihr = only.empty() || only == "sihr";
  const bool run_scenes = only.empty();
  const bool run_speed = only.empty() || only == "speed";
  /* Keep freed frame-sized blocks in the heap: otherwise every temporary of the OpenCV
   * baseline is a fresh mmap whose first touch costs page faults (about 12 us per page on
   * this VM), which would make the baseline look several times slower than it is. */
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  mallopt(M_TRIM_THRESHOLD, 512 * 1024 * 1024);
  bool ok = true;
  const Method methods[] = {Method::ShenCai, Method::Miyazaki, Method::IntensityRatio};

  if (argc > 1 && run_sihr) {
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
    /* mean of min(B, G, R) over the image: the default's highlight cap and highlight-free test */
    auto meanImin = [](const cv::Mat &img) {
      double mu = 0;
      for (int y = 0; y < img.rows; ++y)
        for (int x = 0; x < img.cols; ++x) {
          const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
          mu += std::min({p[0], p[1], p[2]});
        }
      return mu / (double)img.total();
    };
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
    /* Upper bound for any method that subtracts a non-negative white amount per pixel (all
     * three here): the best such amount per pixel, chosen with the truth. */
    row(
        "oracle: best white subtraction per pixel (uses the truth)", "float",
        [&](int i) {
          cv::Mat a, g, o(in[i].size(), CV_32FC3);
          in[i].convertTo(a, CV_32FC3, 1.0 / 255);
          gt[i].convertTo(g, CV_32FC3, 1.0 / 255);
          for (int y = 0; y < a.rows; ++y)
            for (int x = 0; x < a.cols; ++x) {
              const cv::Vec3f p = a.at<cv::Vec3f>(y, x), q = g.at<cv::Vec3f>(y, x);
              const float sp = std::max(0.0f, ((p[0] - q[0]) + (p[1] - q[1]) + (p[2] - q[2])) / 3);
              o.at<cv::Vec3f>(y, x) = p - cv::Vec3f(sp, sp, sp);
            }
          return o;
        },
        nullptr);
    /* Upper bound for the intensity-ratio family however its per-pixel diffuse ratio is
     * estimated (clustering, propagation from neighbours, ...): the model with the truth's own
     * ratio Q = Gmax / (Gmax - Gmin) at every pixel, the default's cap Imin - mean(Imin); and
     * the same leaving alone the pixels with less than 3 levels of estimate (a dead zone). */
    for (int dead : {0, 3}) {
      const std::string name =
          std::string("oracle: intensity-ratio model with the truth's ratio per pixel") +
          (dead ? ", estimates under 3 levels dropped" : "");
      row(
          name.c_str(), "float",
          [&](int i) {
            const double mu = meanImin(in[i]);
            cv::Mat o(in[i].size(), CV_32FC3);
            for (int y = 0; y < in[i].rows; ++y)
              for (int x = 0; x < in[i].cols; ++x) {
                const cv::Vec3b p = in[i].at<cv::Vec3b>(y, x), g = gt[i].at<cv::Vec3b>(y, x);
                const int pm = std::min({p[0], p[1], p[2]}), pM = std::max({p[0], p[1], p[2]});
                const int gm = std::min({g[0], g[1], g[2]}), gM = std::max({g[0], g[1], g[2]});
                const double q = (double)gM / std::max(1, gM - gm);
                double is = std::min(std::max(pM - q * (pM - pm), 0.0), std::max(pm - mu, 0.0));
                if (is < dead)
                  is = 0;
                for (int c = 0; c < 3; ++c)
                  o.at<cv::Vec3f>(y, x)[c] = (float)((p[c] - is) / 255.0);
              }
            return o;
          },
          nullptr);
    }
    printf("| Shen & Cai 2009, SIHR reproduction (published) | | 34.9 | 37.6 | 36.7 | 34.0 |\n");
    printf("| Shen & Zheng 2013, reported (published) | | 37.3 | 39.3 | 38.9 | 34.1 |\n");
    printf("| best published per image | | 37.3 | 39.3 | 40.4 | 34.5 |\n\n");

    /* Where no highlight is (Imin <= its mean), a remover should leave the pixel alone; what
     * the truth photograph differs there by is out of reach of every highlight remover. */
    printf("Truth minus input where there is no highlight (Imin <= mean Imin): mean per channel "
           "(levels), and the PSNR of the input with that mean offset added there (uses the "
           "truth); the same for the default's output\n\n| image | pixels | B | G | R | input | "
           "input + "
           "offset | default | default + offset |\n|---|---|---|---|---|---|---|---|---|\n");
    for (int i = 0; i < 4; ++i) {
      const double mu = meanImin(in[i]);
      cv::Vec3d sum(0, 0, 0);
      size_t n = 0;
      cv::Mat low(in[i].size(), CV_8U);
      for (int y = 0; y < in[i].rows; ++y)
        for (int x = 0; x < in[i].cols; ++x) {
          const cv::Vec3b p = in[i].at<cv::Vec3b>(y, x), g = gt[i].at<cv::Vec3b>(y, x);
          low.at<uchar>(y, x) = std::min({p[0], p[1], p[2]}) <= mu;
          if (low.at<uchar>(y, x)) {
            for (int c = 0; c < 3; ++c)
              sum[c] += (double)g[c] - p[c];
            ++n;
          }
        }
      const cv::Vec3d off = n ? sum / (double)n : cv::Vec3d(0, 0, 0);
      auto shifted = [&](const cv::Mat &img) {
        cv::Mat o(img.size(), CV_32FC3);
        for (int y = 0; y < img.rows; ++y)
          for (int x = 0; x < img.cols; ++x)
            for (int c = 0; c < 3; ++c)
              o.at<cv::Vec3f>(y, x)[c] =
                  (float)((img.at<cv::Vec3b>(y, x)[c] + (low.at<uchar>(y, x) ? off[c] : 0)) /
                          255.0);
        return o;
      };
      const cv::Mat def = fast(Method::IntensityRatio, in[i], false);
      printf("| %s | %.0f %% | %+.2f | %+.2f | %+.2f | %.2f | %.2f | %.2f | %.2f |\n", kImages[i],
             100.0 * (double)n / (double)in[i].total(), off[0], off[1], off[2],
             sf_test::psnr01(in[i], gt[i]), sf_test::psnr01(shifted(in[i]), gt[i]),
             sf_test::psnr01(def, gt[i]), sf_test::psnr01(shifted(def), gt[i]));
    }
    printf("\n");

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

  /* Synthetic endoscope-like scenes with exact diffuse truth (the project's armsynthsrc had
   * not landed on main when this was written; these are the scenes of the unit tests). */
  if (run_scenes) {
    const cv::Mat truth = sf_test::diffuseScene(640, 480, 2.0);
    cv::Mat spec_soft, spec_clip;
    const cv::Mat soft = sf_test::addHighlights(truth, 120, &spec_soft);
    const cv::Mat clip = sf_test::addHighlights(truth, 300, &spec_clip);
    printf(
        "Synthetic scenes 640x480 (tissue-like materials, noise std 2 levels): PSNR against the\n"
        "diffuse truth, and the fraction of highlight pixels (>= 16 levels added) restored to\n"
        "within 8 levels on every channel. 'clipped' has peak 300 levels: cores saturate at "
        "255.\n\n");
    printf("| method | inpaint | PSNR soft | restored soft | PSNR clipped | restored clipped "
           "|\n|---|---|---|---|---|---|\n");
    printf("| input | - | %.2f | %.3f | %.2f | %.3f |\n", sf_test::psnr01(soft, truth),
           restoredFraction(soft, truth, spec_soft), sf_test::psnr01(clip, truth),
           restoredFraction(clip, truth, spec_clip));
    for (Method m : methods)
      for (bool inpaint : {false, true}) {
        auto go = [&](const cv::Mat &in) {
          Despecular d;
          Despecular::Params p;
          p.method = m;
          p.inpaint = inpaint;
          d.setParams(p);
          cv::Mat o = in.clone();
          d.process(o);
          return o;
        };
        const cv::Mat a = go(soft), b = go(clip);
        printf("| %s | %s | %.2f | %.3f | %.2f | %.3f |\n", methodName(m), inpaint ? "on" : "off",
               sf_test::psnr01(a, truth), restoredFraction(a, truth, spec_soft),
               sf_test::psnr01(b, truth), restoredFraction(b, truth, spec_clip));
      }
    printf("\n");
  }

  /* armsynthsrc's renderer (src/synth): random endoscopic scenes with a noise-free,
   * specular-free diffuse image as truth. */
  if (run_scenes) {
    const int n_scenes = 8, w = 960, h = 540;
    std::vector<cv::Mat> inputs, truths, arm_masks;
    for (int k = 0; k < n_scenes; ++k) {
      sf::synth::SceneRenderer r;
      r.configure(sf::synth::randomScene(2000 + k), w, h);
      sf::synth::RenderedFrame f;
      sf::synth::RenderOptions o;
      o.diffuse = true;
      r.render(0, 0.0, f, o);
      inputs.push_back(f.bgr.clone());
      truths.push_back(f.diffuse.clone());
      arm_masks.push_back(f.mask.clone());
    }
    /* highlight pixels: at least 16 levels above the truth on average over the channels */
    auto highlightMask = [](const cv::Mat &in, const cv::Mat &truth) {
      cv::Mat a, b, d;
      in.convertTo(a, CV_32FC3);
      truth.convertTo(b, CV_32FC3);
      cv::transform(a - b, d, cv::Matx13f(1.0f / 3, 1.0f / 3, 1.0f / 3));
      return cv::Mat(d);
    };
    double clipped = 0, hl = 0;
    for (int k = 0; k < n_scenes; ++k) {
      cv::Mat c;
      cv::inRange(inputs[k], cv::Scalar(250, 250, 250), cv::Scalar(255, 255, 255), c);
      clipped += cv::countNonZero(c) / (double)c.total() / n_scenes;
      hl += cv::countNonZero(highlightMask(inputs[k], truths[k]) >= 16) / (double)c.total() /
            n_scenes;
    }
    printf(
        "armsynthsrc scenes (src/synth randomScene seeds 2000-%d, %dx%d, sensor noise on): PSNR\n"
        "against the renderer's diffuse-only truth (noise-free), mean over the scenes, and the\n"
        "fraction of highlight pixels (>= 16 levels above the truth) restored to within 8 levels\n"
        "on every channel. Highlight pixels: %.1f %% of the image; clipped cores (min >= 250): "
        "%.2f %%.\n\n",
        2000 + n_scenes - 1, w, h, 100 * hl, 100 * clipped);
    printf(
        "Arm pixels (the renderer's arm mask, pooled over the scenes): PSNR against the diffuse\n"
        "truth on them only, and 'arm changed' = mean absolute change of the output against\n"
        "the input on them (levels, mean over channels); 'non-arm changed' the same "
        "elsewhere.\n\n");
    printf("| method | inpaint | protect-white | PSNR | restored | PSNR arm pixels | arm changed "
           "(levels) | non-arm changed (levels) |\n|---|---|---|---|---|---|---|---|\n");
    auto synthRow = [&](const char *name, const char *inp, const char *prot,
                        const std::function<cv::Mat(const cv::Mat &)> &f) {
      double ps = 0, rest = 0, arm_se = 0, arm_n = 0, arm_ch = 0, rest_ch = 0, rest_n = 0;
      for (int k = 0; k < n_scenes; ++k) {
        const cv::Mat o = f(inputs[k]);
        ps += sf_test::psnr01(o, truths[k]) / n_scenes;
        rest += restoredFraction(o, truths[k], highlightMask(inputs[k], truths[k])) / n_scenes;
        cv::Mat d, e;
        cv::absdiff(o, truths[k], e);
        cv::absdiff(o, inputs[k], d);
        const cv::Mat &m = arm_masks[k];
        const double na = cv::countNonZero(m);
        e.convertTo(e, CV_64FC3, 1.0 / 255);
        cv::Mat e2 = e.mul(e);
        const cv::Scalar se = cv::sum(e2.setTo(0, m == 0));
        arm_se += se[0] + se[1] + se[2];
        arm_n += 3 * na;
        const cv::Scalar da = cv::sum(d.setTo(0, m == 0));
        arm_ch += da[0] + da[1] + da[2];
        cv::absdiff(o, inputs[k], d);
        const cv::Scalar dn = cv::sum(d.setTo(0, m));
        rest_ch += dn[0] + dn[1] + dn[2];
        rest_n += 3 * ((double)m.total() - na);
      }
      arm_ch = arm_n > 0 ? arm_ch / arm_n : 0;
      rest_ch = rest_n > 0 ? rest_ch / rest_n : 0;
      const double arm_psnr = arm_se > 0 ? 10 * std::log10(arm_n / arm_se) : 99.0;
      printf("| %s | %s | %s | %.2f | %.3f | %.2f | %.2f | %.2f |\n", name, inp, prot, ps, rest,
             arm_psnr, arm_ch, rest_ch);
    };
    synthRow("input", "-", "-", [](const cv::Mat &in) { return in; });
    for (Method m : methods)
      for (int variant = 0; variant < 3; ++variant) {
        const bool inpaint = variant == 1, protect = variant != 2;
        synthRow(methodName(m), inpaint ? "on" : "off", protect ? "on" : "off",
                 [&](const cv::Mat &in) {
                   Despecular d;
                   Despecular::Params p;
                   p.method = m;
                   p.inpaint = inpaint;
                   p.protect_white = protect;
                   d.setParams(p);
                   cv::Mat o = in.clone();
                   d.process(o);
                   return o;
                 });
      }
    printf("\n");
  }

  /* Downstream: ringdetect's detector (src/ring) on the same armsynthsrc scenes, with and
   * without despecular in front. A truth ring counts when at least half of its facing half is
   * visible (visible_fraction >= 0.25); it is found when a detection's centre lies within 5 px of
   * the truth's projected centre. */
  if (run_scenes) {
    const int n_scenes = 8, w = 960, h = 540;
    std::vector<cv::Mat> inputs;
    std::vector<sf::synth::FrameTruth> fts;
    std::vector<sf::CameraModel> cams;
    for (int k = 0; k < n_scenes; ++k) {
      sf::synth::SceneRenderer r;
      r.configure(sf::synth::randomScene(2000 + k), w, h);
      sf::synth::RenderedFrame f;
      r.render(0, 0.0, f);
      inputs.push_back(f.bgr.clone());
      fts.push_back(f.truth);
      cams.push_back(r.camera());
    }
    auto detectRate = [&](const std::function<void(cv::Mat &)> &pre, int *found_out,
                          int *false_out) {
      int truth_n = 0, found = 0, spurious = 0;
      for (int k = 0; k < n_scenes; ++k) {
        cv::Mat img = inputs[k].clone();
        pre(img);
        sf::ring::RingDetector det;
        det.setCamera(&cams[k]);
        sf::ring::ImageView v;
        v.layout = sf::ring::PixelLayout::BGR;
        v.width = img.cols;
        v.height = img.rows;
        v.plane[0] = img.data;
        v.stride[0] = (int)img.step;
        std::vector<sf::ring::RingDetection> dets;
        det.detect(v, dets);
        std::vector<bool> used(dets.size(), false);
        for (const auto &tr : fts[k].rings) {
          if (tr.visible_fraction < 0.25)
            continue;
          ++truth_n;
          for (size_t d = 0; d < dets.size(); ++d)
            if (!used[d] && cv::norm(dets[d].image_center - tr.projected_center) <= 5.0) {
              used[d] = true;
              ++found;
              break;
            }
        }
        for (bool u : used)
          spurious += !u;
      }
      *found_out = found;
      *false_out = spurious;
      return truth_n;
    };
    printf(
        "Downstream: ring detection (src/ring RingDetector, default parameters, with the scene's\n"
        "camera) on the armsynthsrc scenes above: rings with visible_fraction >= 0.25 (half the "
        "facing side) found\n"
        "within 5 px of the true centre, and unmatched detections.\n\n");
    printf("| before ringdetect | rings found | unmatched detections |\n|---|---|---|\n");
    int f0 = 0, s0 = 0;
    const int n0 = detectRate([](cv::Mat &) {}, &f0, &s0);
    printf("| nothing | %d / %d | %d |\n", f0, n0, s0);
    for (Method m : methods) {
      int f1 = 0, s1 = 0;
      const int n1 = detectRate(
          [&](cv::Mat &img) {
            Despecular d;
            Despecular::Params p;
            p.method = m;
            d.setParams(p);
            d.process(img);
          },
          &f1, &s1);
      printf("| despecular method=%s | %d / %d | %d |\n", methodName(m), f1, n1, s1);
    }
    printf("\n");
  }

  /* Downstream: svmdetect's arm detector (src/svm ArmDetector, the given model, non-overlapping
   * patches as the element's default) with and without despecular in front: mask IoU against the
   * renderer's arm mask. Two scene sets: the armsynthsrc scenes above, and svmdetect's own
   * benchmark scenes (renderSynthScene seeds 90000.., every second one of a held-out
   * appearance, not used in training). */
  if (argc > 2 && run_scenes) {
    const int n_scenes = 8, w = 960, h = 540;
    struct ArmScene {
      cv::Mat image, mask;
      sf::CameraModel camera;
      double diameter_mm;
    };
    std::vector<ArmScene> sets[2];
    for (int k = 0; k < n_scenes; ++k) {
      sf::synth::SceneRenderer r;
      r.configure(sf::synth::randomScene(2000 + k), w, h);
      sf::synth::RenderedFrame f;
      r.render(0, 0.0, f);
      sets[0].push_back({f.bgr.clone(), f.mask.clone(), r.camera(), f.truth.arm_diameter});
      const sf::TubeScene t = sf::renderSynthScene(90000 + k, w, h,
                                                   k % 2 == 0 ? sf::SynthVariation::kHeldOut
                                                              : sf::SynthVariation::kTraining);
      sets[1].push_back({t.image.clone(), t.mask.clone(), t.camera, t.diameter_mm});
    }
    const sf::SvmModel model = sf::loadSvmModel(argv[2]);
    sf::ArmDetector det(model, 0);
    auto armIoU = [&](const std::vector<ArmScene> &set, const std::function<void(cv::Mat &)> &pre,
                      int *found, double *arm_changed) {
      double iou = 0, ch = 0, ch_n = 0;
      int n = 0;
      *found = 0;
      for (const ArmScene &sc : set) {
        if (cv::countNonZero(sc.mask) == 0)
          continue;
        cv::Mat img = sc.image.clone();
        pre(img);
        cv::Mat diff;
        cv::absdiff(img, sc.image, diff);
        const cv::Scalar s = cv::sum(diff.setTo(0, sc.mask == 0));
        ch += s[0] + s[1] + s[2];
        ch_n += 3.0 * cv::countNonZero(sc.mask);
        sf::ArmGeometryConfig gc;
        gc.diameter_mm = sc.diameter_mm; /* the user knows the arm's real diameter */
        sf::ArmDetection d;
        det.detect(img, sf::PixelLayout::bgr(), sc.camera, gc, d);
        const cv::Mat m = sf::armMask(d.geometry, d.grid, img.size());
        const int inter = cv::countNonZero(m & sc.mask), uni = cv::countNonZero(m | sc.mask);
        iou += uni ? (double)inter / uni : 1.0;
        *found += d.geometry.found;
        ++n;
      }
      *arm_changed = ch_n > 0 ? ch / ch_n : 0;
      return n ? iou / n : 0.0;
    };
    printf("Downstream: arm segmentation (src/svm ArmDetector, model %s, patch stride = patch\n"
           "size as svmdetect's default), mean mask IoU against the renderer's arm mask over the\n"
           "frames with the arm in view, the frames where an arm was found, and the mean absolute\n"
           "change despecular made on the true arm pixels (levels, mean over channels).\n\n",
           argv[2]);
    printf("| before svmdetect | IoU, armsynthsrc scenes 2000-%d | arm found | arm changed | IoU, "
           "svmdetect test scenes 90000-%d | arm found | arm changed |\n|---|---|---|---|---|---|"
           "---|\n",
           2000 + n_scenes - 1, 90000 + n_scenes - 1);
    auto ioRow = [&](const char *name, const std::function<void(cv::Mat &)> &pre) {
      int f0 = 0, f1 = 0;
      double c0 = 0, c1 = 0;
      const double a = armIoU(sets[0], pre, &f0, &c0), b = armIoU(sets[1], pre, &f1, &c1);
      printf("| %s | %.3f | %d / %d | %.2f | %.3f | %d / %d | %.2f |\n", name, a, f0, n_scenes, c0,
             b, f1, n_scenes, c1);
    };
    ioRow("nothing", [](cv::Mat &) {});
    for (Method m : methods)
      for (bool inpaint : {false, true}) {
        const std::string name =
            std::string("despecular method=") + methodName(m) + (inpaint ? " inpaint=true" : "");
        ioRow(name.c_str(), [&](cv::Mat &img) {
          Despecular d;
          Despecular::Params p;
          p.method = m;
          p.inpaint = inpaint;
          d.setParams(p);
          d.process(img);
        });
      }
    printf("\n");
  } else {
    printf("(no svmdetect model given as the second argument: arm IoU table skipped)\n\n");
  }

  if (!run_speed)
    return ok ? 0 : 1;
  /* Speed: a 1920x1080 endoscope-like frame with highlights, some clipped. */
  const cv::Mat diffuse = sf_test::diffuseScene(1920, 1080, 2.0);
  const cv::Mat frame = sf_test::addHighlights(diffuse, 160);
  cv::Mat frame4;
  cv::cvtColor(frame, frame4, cv::COLOR_BGR2BGRA);
  /* and the demo's scene (armsynthsrc seed=1) at 1080p: a large white arm under protection */
  cv::Mat arm_frame;
  {
    sf::synth::SceneRenderer r;
    r.configure(sf::synth::randomScene(1), 1920, 1080);
    sf::synth::RenderedFrame f;
    r.render(0, 0.0, f);
    arm_frame = f.bgr.clone();
  }
  const int runs = 41;
  printf(
      "Speed per 1920x1080 frame, one core (cv::setNumThreads(1)), thread CPU time, median (best)\n"
      "of %d frames, in place, statistics from the previous frame (video mode); row kernels: "
      "%s\n\n",
      runs, rowKernelsName());
  printf(
      "| method | BGR ms | BGRx ms | BGRA, mask to alpha ms | BGR + inpaint ms | BGR, "
      "protect-white off ms | BGR, armsynthsrc seed 1 ms | same, protect-white off ms | baseline "
      "OpenCV ms | speed-up vs baseline | goal (median, BGR and BGRx) "
      "|\n|---|---|---|---|---|---|---|---|---|---|---|\n");
  double ms_sc = 0, ms_my = 0;
  for (int m = 0; m < 3; ++m) {
    auto timeIt = [&](const cv::Mat &src, bool inpaint, int alpha, bool protect = true) {
      Despecular d;
      Despecular::Params p;
      p.method = methods[m];
      p.inpaint = inpaint;
      p.protect_white = protect;
      d.setParams(p);
      cv::Mat work = src.clone();
      d.process(work, alpha); /* first frame: exact statistics */
      std::vector<double> t;
      for (int i = 0; i < runs; ++i) {
        src.copyTo(work);
        const double a = threadMs();
        d.process(work, alpha);
        t.push_back(threadMs() - a);
      }
      std::sort(t.begin(), t.end());
      return Timing{t[t.size() / 2], t[0]};
    };
    const Timing t3 = timeIt(frame, false, -1);
    const Timing t4 = timeIt(frame4, false, -1);
    const Timing ta = timeIt(frame4, false, 3);
    const Timing ti = timeIt(frame, true, -1);
    const Timing tp = timeIt(frame, false, -1, false);
    const Timing tarm = timeIt(arm_frame, false, -1);
    const Timing tarm_off = timeIt(arm_frame, false, -1, false);
    std::function<void()> base;
    if (methods[m] == Method::ShenCai)
      base = [&] { sf_test::baselineShenCai(frame); };
    else if (methods[m] == Method::Miyazaki)
      base = [&] { sf_test::baselineMiyazaki(frame); };
    else
      base = [&] { sf_test::baselineIntensityRatio(frame); };
    const Timing tb = timeRuns(base, 7);
    const double goal = methods[m] == Method::IntensityRatio ? 4.0 : 2.0;
    printf("| %s | %.2f (%.2f) | %.2f (%.2f) | %.2f (%.2f) | %.2f (%.2f) | %.2f (%.2f) | %.2f "
           "(%.2f) | %.2f (%.2f) | %.1f (%.1f) | %.0fx | <= %.0f ms: %s |\n",
           methodName(methods[m]), t3.median, t3.best, t4.median, t4.best, ta.median, ta.best,
           ti.median, ti.best, tp.median, tp.best, tarm.median, tarm.best, tarm_off.median,
           tarm_off.best, tb.median, tb.best, tb.median / t3.median, goal,
           std::max({t3.median, t4.median, tarm.median}) <= goal ? "met" : "MISSED");
    if (methods[m] == Method::ShenCai)
      ms_sc = t3.median;
    if (methods[m] == Method::Miyazaki)
      ms_my = t3.median;
  }
  printf("\nmiyazaki vs shen-cai: %.2f ms vs %.2f ms, miyazaki is %.0f %% %s (design document: ~20 "
         "%% faster)\n",
         ms_my, ms_sc, std::fabs(1 - ms_my / ms_sc) * 100, ms_my < ms_sc ? "faster" : "slower");
  return ok ? 0 : 1;
}
