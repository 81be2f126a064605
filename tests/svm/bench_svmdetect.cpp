// Benchmark of svmdetect's analysis on scenes NOT used for training: patch accuracy, mask IoU,
// distance error, centre-line error, and time per frame of classification + geometry against
// cv::ml::SVM::predict on the same patches, measured in the same run.
//
//   bench_svmdetect [--model FILE] [--frames N] [--size WxH] [--seed S] [--train20]
//                   [--scenes tube|synth] [--dump DIR]
#include <algorithm>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numeric>
#include <string>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "svm/arm_detector.h"
#include "svm/svm_training.h"
#ifdef SF_HAVE_SYNTH
#include "svm/synth_scenes.h"
#endif
#include "svm/tube_scene.h"

namespace {

// Thread CPU time (ms): the machine is shared, and wall-clock time would count other processes.
double threadMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

struct Stats {
  std::vector<double> v;
  void add(double x) { v.push_back(x); }
  double mean() const {
    return v.empty() ? NAN : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  }
  double pct(double q) const {
    if (v.empty())
      return NAN;
    std::vector<double> s = v;
    std::sort(s.begin(), s.end());
    return s[std::min(s.size() - 1, size_t(q * (s.size() - 1) + 0.5))];
  }
  double max() const { return v.empty() ? NAN : *std::max_element(v.begin(), v.end()); }
};

double distToPolyline2(const cv::Point2d &p, const std::vector<cv::Point2d> &l, int *seg,
                       double *tpar) {
  double best = 1e30;
  for (size_t i = 0; i + 1 < l.size(); ++i) {
    const cv::Point2d d = l[i + 1] - l[i];
    const double dd = d.dot(d);
    const double t = dd > 0 ? std::clamp((p - l[i]).dot(d) / dd, 0.0, 1.0) : 0.0;
    const double dist = cv::norm(p - (l[i] + t * d));
    if (dist < best)
      best = dist, *seg = int(i), *tpar = t;
  }
  return best;
}

double distToPolyline3(const cv::Point3d &p, const std::vector<cv::Point3d> &l) {
  double best = 1e30;
  for (size_t i = 0; i + 1 < l.size(); ++i) {
    const cv::Point3d d = l[i + 1] - l[i];
    const double dd = d.dot(d);
    const double t = dd > 0 ? std::clamp((p - l[i]).dot(d) / dd, 0.0, 1.0) : 0.0;
    best = std::min(best, cv::norm(p - (l[i] + t * d)));
  }
  return best;
}

struct Result {
  Stats patch_acc, patch_acc_region, iou, dist_err_pct, frame_dist_err_pct, lateral_mm, err3d_mm;
  Stats edge_px; // per frame: median signed outline distance to the true silhouette
  Stats t_feat, t_class, t_geom, t_total, t_opencv;
  long decisions = 0, disagreements = 0, fallbacks = 0;
  int frames = 0, frames_found = 0, frames_3d = 0;
  std::vector<std::string> per_frame; // one table row per frame (diagnostics)
};

// Majority label of every grid patch from the true mask.
std::vector<unsigned char> truthPatches(const sf::PatchGrid &g, const cv::Mat &mask) {
  std::vector<unsigned char> t(g.count());
  for (int r = 0; r < g.rows; ++r)
    for (int c = 0; c < g.cols; ++c) {
      const cv::Rect rc = g.rect(r, c);
      t[r * g.cols + c] = cv::countNonZero(mask(rc)) * 2 > rc.area();
    }
  return t;
}

// Accuracy of one frame's result against the exact truth; adds to @res and returns a per-frame
// diagnostic row.
std::string measure(const sf::TubeScene &s, const sf::PatchGrid &grid,
                    const std::vector<float> &scores, const sf::ArmGeometry &geo, Result &res) {
  ++res.frames;
  const std::vector<unsigned char> truth = truthPatches(grid, s.mask);
  long ok = 0, okr = 0, n = 0, fp = 0, fn = 0, fp_instr = 0, fp_hl = 0, arm = 0;
  for (int r = 0; r < grid.rows; ++r)
    for (int c = 0; c < grid.cols; ++c) {
      const int i = r * grid.cols + c;
      const bool t = truth[i], p = scores[i] > 0;
      ok += p == t;
      okr += (geo.found && geo.region.at<uchar>(r, c)) == t;
      arm += t;
      ++n;
      if (p && !t) {
        ++fp;
        const cv::Rect rc = grid.rect(r, c);
        if (!s.instrument.empty() && cv::countNonZero(s.instrument(rc)) * 4 > rc.area())
          ++fp_instr;
        else if (!s.highlight.empty() && cv::countNonZero(s.highlight(rc)) * 10 > rc.area())
          ++fp_hl;
      }
      fn += t && !p;
    }
  res.patch_acc.add(100.0 * ok / n);
  res.patch_acc_region.add(100.0 * okr / n);
  double iou = NAN;
  const int truth_px = cv::countNonZero(s.mask);
  if (truth_px > 0) {
    cv::Mat m = sf::armMask(geo, grid, s.image.size());
    const int inter = cv::countNonZero(m & s.mask), uni = cv::countNonZero(m | s.mask);
    iou = uni ? double(inter) / uni : 1.0;
    res.iou.add(iou);
  }
  if (geo.found)
    ++res.frames_found;
  Stats dist, lat, sdist;
  double frame_dist = NAN;
  if (geo.has_3d && !s.backbone.empty()) {
    ++res.frames_3d;
    std::vector<cv::Point2d> bb_px;
    for (const auto &b : s.backbone)
      bb_px.push_back(s.camera.project(b));
    double zsum = 0, ztrue_sum = 0;
    int nz = 0;
    for (size_t i = 0; i < geo.centerline.size(); ++i) {
      int seg = 0;
      double t = 0;
      const double dpx = distToPolyline2(geo.centerline[i], bb_px, &seg, &t);
      const cv::Point3d bt = s.backbone[seg] + t * (s.backbone[seg + 1] - s.backbone[seg]);
      // Samples beyond the backbone's ends (the tip cap) are compared with the end point.
      res.lateral_mm.add(dpx * bt.z / s.camera.fx);
      lat.add(dpx * bt.z / s.camera.fx);
      res.err3d_mm.add(distToPolyline3(geo.centerline_3d[i], s.backbone));
      if (bt.z >= 40 && bt.z <= 100 && geo.measured[i]) {
        const double e = 100.0 * std::abs(geo.centerline_3d[i].z - bt.z) / bt.z;
        res.dist_err_pct.add(e);
        dist.add(e);
        sdist.add(100.0 * (geo.centerline_3d[i].z - bt.z) / bt.z);
      }
      zsum += geo.centerline_3d[i].z;
      ztrue_sum += bt.z;
      ++nz;
    }
    if (nz) {
      frame_dist = 100.0 * std::abs(zsum - ztrue_sum) / ztrue_sum;
      res.frame_dist_err_pct.add(frame_dist);
    }
  }
  // Signed distance of the outline points to the true silhouette (px, > 0 = outside the arm):
  // a systematic edge bias shows up here before it shows in the distance.
  Stats edge;
  if (!geo.outline_left.empty() && truth_px > 0) {
    cv::Mat din, dout, inv = s.mask == 0;
    cv::distanceTransform(s.mask, din, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    cv::distanceTransform(inv, dout, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    for (const auto *ol : {&geo.outline_left, &geo.outline_right})
      for (const auto &p : *ol) {
        const int x = int(std::floor(p.x)), y = int(std::floor(p.y));
        if (x < 1 || y < 1 || x >= s.mask.cols - 1 || y >= s.mask.rows - 1)
          continue;
        // Pixel-centre distances; the boundary lies half a pixel from the last inside pixel.
        edge.add(s.mask.at<uchar>(y, x) ? -(din.at<float>(y, x) - 0.5)
                                        : dout.at<float>(y, x) - 0.5);
      }
  }
  res.edge_px.add(edge.pct(0.5));
  char row[512];
  std::snprintf(
      row, sizeof row,
      "| %s | %ld | %ld | %ld | %ld | %ld | %ld | %.2f | %.3f | %+.1f | %.1f (%+.1f) | %.1f | "
      "%.2f |",
      s.has_instrument ? "yes" : "no", arm, long(geo.region_patches), fp, fp_instr, fp_hl, fn,
      100.0 * ok / n, iou, edge.pct(0.5), dist.mean(), sdist.mean(), frame_dist, lat.mean());
  res.per_frame.push_back(row);
  return row;
}

std::string g_dump; // --dump DIR: one overlay PNG per frame (diagnostics)

// Overlay: true silhouette (green contour), patches scored arm (red dots), kept region (red
// squares), outline (yellow) and centre line (cyan).
void dumpFrame(const std::string &name, const sf::TubeScene &s, const sf::PatchGrid &g,
               const std::vector<float> &scores, const sf::ArmGeometry &geo) {
  cv::Mat o = s.image.clone();
  std::vector<std::vector<cv::Point>> cont;
  cv::findContours(s.mask.clone(), cont, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(o, cont, -1, {0, 255, 0}, 2);
  for (int r = 0; r < g.rows; ++r)
    for (int c = 0; c < g.cols; ++c) {
      const cv::Rect rc = g.rect(r, c);
      if (scores[r * g.cols + c] > 0)
        cv::circle(o, (rc.tl() + rc.br()) / 2, 3, {0, 0, 255}, -1);
      if (geo.found && geo.region.at<uchar>(r, c))
        cv::rectangle(o, rc, {0, 0, 200}, 1);
    }
  for (size_t i = 0; i + 1 < geo.outline_left.size(); ++i) {
    cv::line(o, geo.outline_left[i], geo.outline_left[i + 1], {0, 255, 255}, 1);
    cv::line(o, geo.outline_right[i], geo.outline_right[i + 1], {0, 255, 255}, 1);
  }
  for (size_t i = 0; i + 1 < geo.centerline.size(); ++i)
    cv::line(o, geo.centerline[i], geo.centerline[i + 1], {255, 255, 0}, 2);
  cv::resize(o, o, o.size() / 2, 0, 0, cv::INTER_AREA);
  cv::imwrite(g_dump + "/" + name + ".png", o);
}

Result evaluate(sf::ArmDetector &det, const std::vector<sf::TubeScene> &scenes, bool timing) {
  Result res;
  sf::ArmGeometryConfig gc;
  sf::ArmDetection d;
  cv::Mat feats;
  std::vector<float> ref;
  for (const auto &s : scenes) {
    gc.diameter_mm = s.diameter_mm; // the user knows the real diameter of the arm
    // The machine is shared: time each step as the best of several runs (the first run also
    // warms up the buffers), as is usual for wall-clock micro-benchmarks.
    const int reps = timing ? 5 : 1;
    double bf = 1e30, bc = 1e30, bg = 1e30, bt = 1e30, bo = 1e30;
    for (int rep = 0; rep < reps; ++rep) {
      det.detect(s.image, sf::PixelLayout::bgr(), s.camera, gc, d);
      bf = std::min(bf, d.ms_features), bc = std::min(bc, d.ms_classify);
      bg = std::min(bg, d.ms_geometry);
      bt = std::min(bt, d.ms_features + d.ms_classify + d.ms_geometry);
    }
    res.fallbacks += det.classifier().lastFallbacks();
    if (timing) {
      res.t_feat.add(bf);
      res.t_class.add(bc);
      res.t_geom.add(bg);
      res.t_total.add(bt);
      det.features().computeGrid(s.image, sf::PixelLayout::bgr(), d.grid, feats);
      for (int rep = 0; rep < 3; ++rep) {
        const double t0 = threadMs();
        det.classifier().scoresOpenCV(feats, ref);
        bo = std::min(bo, threadMs() - t0);
      }
      res.t_opencv.add(bo);
      // Decisions against cv::ml::SVM::predict (labels) on the same patches.
      cv::Mat std = feats.clone(), lab;
      det.model().standardise(std);
      det.model().svm->predict(std, lab);
      for (int i = 0; i < lab.rows; ++i) {
        ++res.decisions;
        res.disagreements += (d.scores[i] > 0) != (std::lround(lab.at<float>(i)) == sf::kArmLabel);
      }
    }
    if (!g_dump.empty() && timing)
      dumpFrame("frame" + std::to_string(res.frames), s, d.grid, d.scores, d.geometry);
    measure(s, d.grid, d.scores, d.geometry, res);
  }
  return res;
}

// The geometry alone: the true patch labels (+1 arm / -1 background by majority) as scores, so
// the errors left are the geometry's, not the classifier's.
Result evaluateGeometryOnTruth(const std::vector<sf::TubeScene> &scenes, int patch) {
  Result res;
  sf::ArmGeometryConfig gc;
  sf::ArmGeometryEstimator est;
  sf::ArmGeometry geo;
  for (const auto &s : scenes) {
    gc.diameter_mm = s.diameter_mm;
    const sf::PatchGrid g = sf::PatchGrid::centred(s.image.cols, s.image.rows, patch, patch);
    const std::vector<unsigned char> t = truthPatches(g, s.mask);
    std::vector<float> scores(t.size());
    for (size_t i = 0; i < t.size(); ++i)
      scores[i] = t[i] ? 1.f : -1.f;
    est.estimate(scores, g, s.image, sf::PixelLayout::bgr(), s.camera, gc, geo);
    measure(s, g, scores, geo, res);
  }
  return res;
}

void printPerFrame(const char *title, const Result &r, unsigned seed0) {
  std::printf("\nper frame, %s (FP: false arm patches, of them on an instrument / on a specular "
              "highlight; FN: missed arm patches)\n",
              title);
  std::printf("| frame | seed | held out | instrument | arm patches | region | FP | FP instr. | "
              "FP highl. | FN | patch acc. %% | IoU | edge px | dist. err. %% (signed) | frame "
              "dist. err. %% | "
              "lateral mm |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (size_t k = 0; k < r.per_frame.size(); ++k)
    std::printf("| %zu | %u | %s %s\n", k, seed0 + unsigned(k), k % 2 == 0 ? "yes" : "no",
                r.per_frame[k].c_str());
}

bool g_synth = false; // scenes of the project renderer instead of the tube test scenes

// Test scenes: every second one of a held-out appearance (see the scene sources).
std::vector<sf::TubeScene> renderScenes(int n, int w, int h, unsigned seed0) {
  std::vector<sf::TubeScene> v;
  for (int k = 0; k < n; ++k) {
    const unsigned seed = seed0 + unsigned(k);
#ifdef SF_HAVE_SYNTH
    if (g_synth) {
      v.push_back(sf::renderSynthScene(
          seed, w, h, k % 2 == 0 ? sf::SynthVariation::kHeldOut : sf::SynthVariation::kTraining));
      continue;
    }
#endif
    sf::TubeSceneParams p;
    p.width = w, p.height = h;
    p.seed = seed;
    // Alternate the held-out style 5 (dim, dark tissue, bluish arm) with seen styles.
    p.style = k % 2 == 0 ? 5 : int(p.seed % 5);
    v.push_back(sf::renderTubeScene(p));
  }
  return v;
}

sf::LabelledImage trainingFrame(unsigned seed, int w, int h) {
#ifdef SF_HAVE_SYNTH
  if (g_synth) {
    auto s = sf::renderSynthScene(seed, w, h, sf::SynthVariation::kTraining);
    return {"train", s.image, s.mask};
  }
#endif
  sf::TubeSceneParams p;
  p.width = w, p.height = h;
  p.seed = seed;
  p.style = int(p.seed % 5);
  auto s = sf::renderTubeScene(p);
  return {"train", s.image, s.mask};
}

void printAccuracy(const char *title, const Result &r) {
  std::printf("\n%s (%d frames, arm found in %d, 3-D in %d)\n", title, r.frames, r.frames_found,
              r.frames_3d);
  std::printf("| quantity | mean | median | p90 | max | goal |\n|---|---|---|---|---|---|\n");
  auto row = [](const char *q, const Stats &s, const char *goal) {
    std::printf("| %s | %.3f | %.3f | %.3f | %.3f | %s |\n", q, s.mean(), s.pct(0.5), s.pct(0.9),
                s.max(), goal);
  };
  row("patch accuracy, raw SVM (%)", r.patch_acc, ">= 97");
  row("patch accuracy, kept region (%)", r.patch_acc_region, "");
  row("mask IoU", r.iou, ">= 0.90");
  row("distance error per sample, 40-100 mm (%)", r.dist_err_pct, "<= 5");
  row("distance error per frame, mean depth (%)", r.frame_dist_err_pct, "<= 5");
  row("centre line lateral error (mm)", r.lateral_mm, "<= 1");
  row("centre line 3-D error (mm)", r.err3d_mm, "");
}

} // namespace

int main(int argc, char **argv) {
  std::string model_path = sf::defaultSvmModelPath();
  int frames = 10, w = 1920, h = 1080;
  unsigned seed = 90000;
  bool train20 = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--model" && i + 1 < argc)
      model_path = argv[++i];
    else if (a == "--frames" && i + 1 < argc)
      frames = std::atoi(argv[++i]);
    else if (a == "--size" && i + 1 < argc)
      std::sscanf(argv[++i], "%dx%d", &w, &h);
    else if (a == "--seed" && i + 1 < argc)
      seed = unsigned(std::atol(argv[++i]));
    else if (a == "--dump" && i + 1 < argc)
      g_dump = argv[++i];
    else if (a == "--train20")
      train20 = true;
    else if (a == "--scenes" && i + 1 < argc) {
      const std::string v = argv[++i];
#ifdef SF_HAVE_SYNTH
      g_synth = v == "synth";
#endif
      if (v != "tube" && !g_synth) {
        std::fprintf(stderr, "bench_svmdetect: scenes '%s' not available\n", v.c_str());
        return 2;
      }
    } else {
      std::fprintf(stderr, "usage: bench_svmdetect [--model FILE] [--frames N] [--size WxH] "
                           "[--seed S] [--train20] [--scenes tube|synth] [--dump DIR]\n");
      return 2;
    }
  }
  if (model_path.empty()) {
    std::fprintf(stderr, "bench_svmdetect: no model (give --model)\n");
    return 1;
  }
  cv::setNumThreads(1); // the goal is per core
  sf::SvmModel model = sf::loadSvmModel(model_path);
  std::printf("svmdetect benchmark: %d test scenes %dx%d (%s, seeds %u..%u, not used in "
              "training; every second one of a held-out appearance), 1 thread\n",
              frames, w, h, g_synth ? "project renderer src/synth" : "tube test renderer", seed,
              seed + frames - 1);
  std::printf("model: %s\n  %s\n", model_path.c_str(), model.describe().c_str());
  sf::ArmDetector det(model, 0);
  const auto scenes = renderScenes(frames, w, h, seed);
  const Result r = evaluate(det, scenes, true);
  printAccuracy("accuracy, default model", r);
  printPerFrame("default model", r, seed);
  const Result rg = evaluateGeometryOnTruth(scenes, model.features.patch_size);
  printAccuracy("geometry alone: true patch labels in, geometry out", rg);
  printPerFrame("geometry alone", rg, seed);
  double load[3] = {0, 0, 0};
  if (FILE *f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf %lf %lf", &load[0], &load[1], &load[2]) != 3)
      load[0] = -1;
    std::fclose(f);
  }
  std::printf("\nthread CPU time per %dx%d frame (%s), 1 thread, best of 5 runs per frame (3 for "
              "predict), "
              "load average %.2f, %ld patches per frame\n",
              w, h, det.classifier().collapsed() ? "collapsed cubic" : "OpenCV predict", load[0],
              r.decisions / std::max(1, r.frames));
  std::printf("| step | mean ms | median ms | max ms |\n|---|---|---|---|\n");
  auto trow = [](const char *q, const Stats &s) {
    std::printf("| %s | %.3f | %.3f | %.3f |\n", q, s.mean(), s.pct(0.5), s.max());
  };
  trow("features", r.t_feat);
  trow("classification (collapsed SVM)", r.t_class);
  trow("geometry", r.t_geom);
  trow("total: classification + geometry", r.t_total);
  trow("baseline: cv::ml::SVM::predict, same patches", r.t_opencv);
  std::printf("ratio predict / collapsed classification: %.1fx; predict / total: %.1fx\n",
              r.t_opencv.mean() / r.t_class.mean(), r.t_opencv.mean() / r.t_total.mean());
  std::printf("decisions compared with cv::ml::SVM::predict: %ld, different: %ld, near-boundary "
              "re-evaluations: %ld\n",
              r.decisions, r.disagreements, r.fallbacks);

  if (train20) {
    // What a user can label by hand: 20 frames, same sampling and grid.
    std::vector<sf::LabelledImage> imgs;
    for (int k = 0; k < 20; ++k)
      imgs.push_back(trainingFrame(20000 + unsigned(k), w, h));
    sf::PatchSamples samp = sf::samplePatches(imgs, model.features, sf::PatchSampling());
    sf::SvmTrainingConfig tc;
    sf::TrainingReport rep;
    sf::SvmModel m20 = sf::trainSvmModel(samp, model.features, tc, &rep);
    // The same hard-sample mining round as the shipped default model (docs/svmdetect.md).
    sf::HardSampleMining mining;
    mining.rounds = 1, mining.max_per_class = 800, mining.margin = 0;
    const sf::MiningReport mr = sf::mineHardSamples(imgs, m20, sf::PatchSampling(), mining, samp);
    m20 = sf::trainSvmModel(samp, model.features, tc, &rep);
    std::printf("\n20-frame model: hard-sample mining added %ld background + %ld arm patches\n",
                mr.added_background, mr.added_arm);
    sf::ArmDetector det20(m20, 0);
    const Result r20 = evaluate(det20, scenes, false);
    std::printf("\nmodel trained on only 20 frames (%dx%d, seeds 20000..20019, same scene source): "
                "%s, CV accuracy "
                "%.4f\n",
                w, h, m20.describe().c_str(), rep.best.cv.accuracy());
    printAccuracy("accuracy, 20-frame model", r20);
  }
  return 0;
}
