// Diagnosis of the half-arc edge-ellipse centre error of bench_ringdetect (issue 4), behind
// RING_BENCH_HALFARC=1. Per posed ring of the arm scenes:
//  - decomposition of the reported edge ellipses' centre error along / across the projected arm
//    axis (signs: towards the tip, towards the visible side of the arc);
//  - model check: points exactly on the true edge conics over the phases where the tube faces
//    the camera, fitted with the band model from the true pose (error ~0 unless the model and
//    the renderer disagree);
//  - point check: sub-pixel edge points searched from the true conics in the frame, their signed
//    orthogonal distance to the truth (> 0 towards the band) by position along the arc, and the
//    band fit of those points.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "ring/band_fit.h"
#include "ring/center_covariance.h"
#include "ring/circle_pose.h"
#include "ring/green_mask.h"
#include "ring/ring_detector.h"
#include "ring/subpixel_edges.h"
#include "synth/scene_renderer.h"

namespace sftest {

struct HalfArcDiag {
  struct Acc {
    double s = 0, s2 = 0;
    size_t n = 0;
    void add(double v) {
      s += v;
      s2 += v * v;
      ++n;
    }
    double mean() const { return n ? s / n : NAN; }
    double rms() const { return n ? std::sqrt(s2 / n) : NAN; }
  };
  // reported edges: centre error components; model check; point check
  Acc along, across, total;
  Acc exact_edge, exact_center_mm, exact_normal_deg;
  Acc sub_edge, sub_center_mm, sub_normal_deg;
  // the same points, fit started from the reported pose; points searched along the reported
  // edge ellipses
  Acc sub_det_edge, sub_det_iter, sub_true_iter, rep_search_edge;
  Acc pt_bins[5], pt_all;
  // fits of the true foot points moved by parts of the measured point offsets
  Acc part_edge[3], part_normal[3], part_off[3];
  Acc along_vis;
  // Cramer-Rao-style prediction: the edge-ellipse centre variance that the band fit's own
  // normal equations give for the measured point offsets (their scale s and correlation tau),
  // with the detector's thinning (200 points per edge) and with every point; for all the
  // offsets and for their high-frequency part.
  Acc crb_var[2][2];
  // Per half-arc edge: the reported centre error, the prediction above (all the offsets, <= 200
  // points per edge) and the ring's b/a, to see which edges carry the table's RMS.
  struct EdgeRecord {
    double reported, predicted, predicted_hf, ba;
  };
  std::vector<EdgeRecord> records;
  double last_pred[2] = {NAN, NAN}, last_pred_hf[2] = {NAN, NAN};
  sf::ring::CenterCovarianceEstimator cov_est;
  std::vector<cv::Point2d> part[3][2];
  // offsets by image distance from the tube's silhouette, and fits without the points near it
  static constexpr int kSilBins = 8;
  Acc sil_bins[kSilBins];
  static constexpr double kSilCut[3] = {2, 4, 8};
  Acc silcut_edge[3], silcut_normal[3];
  std::vector<cv::Point2d> silcut[3][2];
  sf::ring::BandFitter fitter;
  std::vector<cv::Point2d> exact[2], sub[2];
  std::vector<double> phase;
  cv::Mat green, blur;

  static sf::ring::Ellipse toEllipse(const sf::synth::ProjectedEllipse &p) {
    sf::ring::Ellipse e;
    e.cx = p.cx;
    e.cy = p.cy;
    e.a = p.a;
    e.b = p.b;
    e.theta = p.angle_deg * CV_PI / 180;
    return e;
  }

  // The true 3-D edge circle (its closed-form solution nearest the true ring normal).
  static bool trueEdge(const sf::synth::TruthRing &t, int q, const sf::CameraModel &cam, double R,
                       cv::Vec3d &c, cv::Vec3d &n) {
    sf::ring::CirclePose s[2];
    if (sf::ring::circlePosesFromEllipse(toEllipse(t.edges[q]), cam, R, s) != 2)
      return false;
    const int k =
        std::abs(s[0].normal.dot(t.normal)) >= std::abs(s[1].normal.dot(t.normal)) ? 0 : 1;
    c = s[k].center;
    n = s[k].normal.dot(t.normal) >= 0 ? s[k].normal : -s[k].normal;
    return true;
  }

  // Predicted variance (px^2, sum over x and y) of each edge ellipse's centre from the fit's
  // parameter covariance (noise part: tau s^2 (J^T W J + P)^-1) through the numerical
  // derivatives of the projected edge circles' centres.
  void predictEdgeVariance(const std::vector<cv::Point2d> *ps[2], const sf::CameraModel &cam,
                           double R, double w, const sf::ring::BandFitResult &f,
                           const sf::ring::BandFitParams &bp, int which) {
    using namespace sf::ring;
    CovarianceParams cp;
    cp.calibration = 1;
    cp.edge_offset_px = 0;
    for (int all = 0; all < 2; ++all) {
      BandFitParams fp = bp;
      if (all)
        fp.max_points_per_edge = 100000;
      CenterCovariance c;
      if (!cov_est.bandFit(ps, cam, R, w, f, fp, cp, c))
        continue;
      const Eigen::Matrix<double, 9, 9> &S = cov_est.parameterNoise();
      for (int q = 0; q < 2; ++q) {
        Eigen::Matrix<double, 2, 9> G = Eigen::Matrix<double, 2, 9>::Zero();
        bool ok = true;
        for (int j = 0; j < cov_est.parameterCount() && ok; ++j) {
          const double h = j < 3 ? 1e-3 : 1e-5;
          double d[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
          Ellipse e[2];
          for (int sgn = 0; sgn < 2 && ok; ++sgn) {
            d[j] = sgn ? -h : h;
            cv::Vec3d ce, ne;
            bandEdgeCircle(applyBandStep(f.model, d, 9), w, q == 0 ? -1 : 1, ce, ne);
            ok = projectCircle(cam, ce, ne, R, e[sgn]);
          }
          G(0, j) = (e[0].cx - e[1].cx) / (2 * h);
          G(1, j) = (e[0].cy - e[1].cy) / (2 * h);
        }
        if (ok) {
          crb_var[which][all].add((G * S * G.transpose()).trace());
          if (all == 0)
            (which == 0 ? last_pred : last_pred_hf)[q] = std::sqrt((G * S * G.transpose()).trace());
        }
      }
    }
  }

  void add(const sf::synth::RenderedFrame &fr, const sf::synth::TruthRing &t,
           const sf::ring::RingDetection &d, const sf::CameraModel &cam,
           const sf::ring::RingDetectorParams &P, const sf::ring::ImageView &img, bool verbose) {
    using namespace sf::ring;
    const double R = 0.5 * P.ring_diameter_mm, w = P.band_width_mm;
    const int W = fr.bgr.cols, H = fr.bgr.rows;
    // Projected arm axis at the ring (towards the tip).
    const cv::Point2d pc = projectUndistorted(cam, t.center);
    cv::Point2d ax = projectUndistorted(cam, t.center + 1.0 * t.normal) - pc;
    ax *= 1.0 / std::max(1e-9, cv::norm(ax));
    const cv::Point2d perp(-ax.y, ax.x);
    double phi_range[2][2];
    bool have[2] = {false, false};
    cv::Vec3d ec[2], en[2];
    for (int q = 0; q < 2; ++q) {
      exact[q].clear();
      cv::Vec3d c, n;
      if (!trueEdge(t, q, cam, R, c, n))
        continue;
      ec[q] = c;
      en[q] = n;
      cv::Vec3d u = n.cross(std::abs(n[0]) < 0.9 ? cv::Vec3d(1, 0, 0) : cv::Vec3d(0, 1, 0));
      u = cv::normalize(u);
      const cv::Vec3d v = n.cross(u);
      // Visible run of phases on the circle (facing the camera, in the image), from its start.
      const int M = 1440;
      std::vector<char> vis(M);
      std::vector<cv::Point2d> px(M);
      for (int j = 0; j < M; ++j) {
        const double a = 2 * CV_PI * j / M;
        const cv::Vec3d rad = std::cos(a) * u + std::sin(a) * v, p = c + R * rad;
        px[j] = projectUndistorted(cam, p);
        vis[j] = p[2] > 1e-6 && rad.dot(p) < 0 && px[j].x >= 0 && px[j].y >= 0 && px[j].x < W &&
                 px[j].y < H;
      }
      int start = -1;
      for (int j = 0; j < M && start < 0; ++j)
        if (vis[j] && !vis[(j + M - 1) % M])
          start = j;
      if (start < 0)
        continue;
      for (int j = 0; j < M && vis[(start + j) % M]; ++j)
        exact[q].push_back(px[(start + j) % M]);
      if (exact[q].size() < 20)
        continue;
      // Ellipse phases of the run's ends, ordered so that the run is phi0 -> phi1.
      const Ellipse te = toEllipse(t.edges[q]);
      double p0 = te.phaseOf(exact[q].front()), p1 = te.phaseOf(exact[q].back()),
             pm = te.phaseOf(exact[q][exact[q].size() / 2]);
      auto wrapUp = [](double x, double from) {
        while (x < from)
          x += 2 * CV_PI;
        while (x >= from + 2 * CV_PI)
          x -= 2 * CV_PI;
        return x;
      };
      if (wrapUp(pm, p0) > wrapUp(p1, p0))
        std::swap(p0, p1);
      phi_range[q][0] = p0;
      phi_range[q][1] = wrapUp(p1, p0);
      have[q] = true;
    }
    // Reported edges against the truth: along / across the arm axis.
    double rep_err[2] = {NAN, NAN};
    last_pred[0] = last_pred[1] = last_pred_hf[0] = last_pred_hf[1] = NAN;
    for (int e = 0; e < d.n_edges; ++e) {
      int bq = 0;
      double best = 1e9;
      for (int q = 0; q < 2; ++q) {
        const double eq = std::hypot(d.edges[e].ellipse.cx - t.edges[q].cx,
                                     d.edges[e].ellipse.cy - t.edges[q].cy);
        if (eq < best) {
          best = eq;
          bq = q;
        }
      }
      const cv::Point2d err(d.edges[e].ellipse.cx - t.edges[bq].cx,
                            d.edges[e].ellipse.cy - t.edges[bq].cy);
      double sgn = 1;
      if (!exact[bq].empty()) {
        const cv::Point2d mid = exact[bq][exact[bq].size() / 2];
        sgn = (mid - cv::Point2d(t.edges[bq].cx, t.edges[bq].cy)).dot(perp) >= 0 ? 1 : -1;
      }
      along.add(err.dot(ax));
      across.add(sgn * err.dot(perp));
      if (!exact[bq].empty()) {
        const cv::Point2d mid = exact[bq][exact[bq].size() / 2];
        const double sv = (mid - cv::Point2d(t.edges[bq].cx, t.edges[bq].cy)).dot(ax) >= 0 ? 1 : -1;
        along_vis.add(sv * err.dot(ax));
      }
      total.add(cv::norm(err));
      if (e < 2)
        rep_err[e] = cv::norm(err);
    }
    if (!have[0] || !have[1])
      return;
    const int side[2] = {-1, 1};
    BandModel init;
    init.center = t.center;
    init.normal = t.normal;
    const std::vector<cv::Point2d> *pp[2] = {&exact[0], &exact[1]};
    BandFitResult f;
    double ex_e[2] = {NAN, NAN};
    if (fitter.fit(pp, side, cam, R, w, init, P.band_fit, f)) {
      for (int q = 0; q < 2; ++q) {
        ex_e[q] = std::hypot(f.edges[q].cx - t.edges[q].cx, f.edges[q].cy - t.edges[q].cy);
        exact_edge.add(ex_e[q]);
      }
      exact_center_mm.add(cv::norm(f.model.center - t.center));
      exact_normal_deg.add(axisAngleDeg(f.model.normal, t.normal));
    }
    // Sub-pixel points searched from the true conics over the visible phases.
    double pt_mean[2] = {NAN, NAN};
    for (int q = 0; q < 2; ++q) {
      sub[q].clear();
      const Ellipse te = toEllipse(t.edges[q]);
      cv::Rect bb(static_cast<int>(te.cx - te.a) - 8, static_cast<int>(te.cy - te.a) - 8,
                  static_cast<int>(2 * te.a) + 16, static_cast<int>(2 * te.a) + 16);
      bb &= cv::Rect(0, 0, W, H);
      if (bb.width < 8 || bb.height < 8)
        continue;
      sf::ring::edgeImage(img, bb, P.edge_luma_weight, green);
      cv::GaussianBlur(green, blur, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
      phase.clear();
      subpixelEdgesAlongEllipse(blur, bb.tl(), te, phi_range[q][0], phi_range[q][1], nullptr,
                                P.edges, sub[q], &phase);
      const EllipseDistance dist(te);
      Acc m;
      std::vector<double> off;
      std::vector<cv::Point2d> foot, nrmv;
      for (size_t i = 0; i < sub[q].size(); ++i) {
        double ph = 0;
        const double r = orthogonalDistance(te, sub[q][i], &ph);
        if (std::abs(r) > 1.5)
          continue;
        off.push_back(r);
        foot.push_back(te.point(ph));
        nrmv.push_back(te.normal(ph));
      }
      for (int k = 0; k < 3; ++k) {
        part[k][q].clear();
        silcut[k][q].clear();
      }
      for (size_t i = 0; i < sub[q].size(); ++i) {
        const double ds = sf::ring::edgeOutlineDistancePx(cam, ec[q], en[q], R, sub[q][i]);
        const double r = orthogonalDistance(te, sub[q][i]);
        if (std::abs(r) <= 1.5)
          sil_bins[std::min(kSilBins - 1, static_cast<int>(ds / 2))].add(r);
        if (std::getenv("RING_BENCH_PROFILES") && ds < 3 && std::abs(r) <= 1.5) {
          double ph = 0;
          orthogonalDistance(te, sub[q][i], &ph);
          const cv::Point2d f = te.point(ph), nn = te.normal(ph);
          const cv::Point2d a = f + 2.0 * nn - cv::Point2d(bb.tl()),
                            b = f - 2.0 * nn - cv::Point2d(bb.tl());
          const double sg =
              sampleBilinear(blur, a.x, a.y) >= sampleBilinear(blur, b.x, b.y) ? 1.0 : -1.0;
          std::printf("PROF ds=%.2f off=%+.3f band=%s:", ds, r, sg > 0 ? "out" : "in");
          for (int k = -8; k <= 8; ++k) {
            const cv::Point2d z = f + (sg * 0.5 * k) * nn - cv::Point2d(bb.tl());
            std::printf(" %.0f", sampleBilinear(blur, z.x, z.y));
          }
          std::printf("\n");
        }
        for (int k = 0; k < 3; ++k)
          if (ds >= kSilCut[k])
            silcut[k][q].push_back(sub[q][i]);
      }
      if (std::getenv("RING_BENCH_OFFBINS") && off.size() > 20) {
        // RING_BENCH_OFFBINS=1: each edge's mean point offset (px, + outside the true ellipse) in
        // 12 bins along its visible arc (point order): where along the arc the bias sits.
        std::printf("OFFBINS z=%.1f edge %d n=%zu:", cv::norm(t.center), q, off.size());
        for (int bn = 0; bn < 12; ++bn) {
          double sm = 0;
          int cn = 0;
          for (size_t i = bn * off.size() / 12; i < (bn + 1) * off.size() / 12; ++i) {
            sm += off[i];
            ++cn;
          }
          std::printf(" %+.3f", cn ? sm / cn : 0.0);
        }
        std::printf("\n");
      }
      const int hwin = 15;
      for (size_t i = 0; i < off.size(); ++i) {
        double sm = 0;
        int cnt = 0;
        for (int j = -hwin; j <= hwin; ++j) {
          const long ii = static_cast<long>(i) + j;
          if (ii >= 0 && ii < static_cast<long>(off.size())) {
            sm += off[ii];
            ++cnt;
          }
        }
        sm /= cnt;
        part_off[0].add(off[i]);
        part_off[1].add(sm);
        part_off[2].add(off[i] - sm);
        part[0][q].push_back(foot[i] + off[i] * nrmv[i]);
        part[1][q].push_back(foot[i] + sm * nrmv[i]);
        part[2][q].push_back(foot[i] + (off[i] - sm) * nrmv[i]);
      }
      for (size_t i = 0; i < sub[q].size(); ++i) {
        const cv::Point2d &p = sub[q][i];
        const double r = dist(p);
        // Band side: the greener of the two sides along the ellipse normal.
        const cv::Point2d nrm = te.normal(te.phaseOf(p));
        const cv::Point2d a = p + 2.0 * nrm - cv::Point2d(bb.tl()),
                          b = p - 2.0 * nrm - cv::Point2d(bb.tl());
        const double s =
            sampleBilinear(blur, a.x, a.y) >= sampleBilinear(blur, b.x, b.y) ? 1.0 : -1.0;
        if (std::abs(r) > 1.5)
          continue; // another edge or a highlight: not this edge's point error
        double fr01 = (phase[i] - phi_range[q][0]) / (phi_range[q][1] - phi_range[q][0]);
        fr01 = std::min(0.999, std::max(0.0, fr01));
        pt_bins[static_cast<int>(fr01 * 5)].add(s * r);
        pt_all.add(s * r);
        m.add(s * r);
      }
      pt_mean[q] = m.mean();
    }
    // Points searched along the reported edge ellipses (the detector's last search follows its
    // own per-edge ellipses; these are the band fit's) over the true visible phases, fitted
    // from the truth: does the search start matter?
    {
      std::vector<cv::Point2d> rs[2];
      for (int q = 0; q < 2; ++q) {
        const Ellipse te = toEllipse(t.edges[q]);
        int be = -1;
        double bd = 3.0;
        for (int e = 0; e < d.n_edges; ++e) {
          const double de =
              std::hypot(d.edges[e].ellipse.cx - te.cx, d.edges[e].ellipse.cy - te.cy);
          if (de < bd) {
            bd = de;
            be = e;
          }
        }
        if (be < 0)
          continue;
        const Ellipse &re = d.edges[be].ellipse;
        cv::Rect bb(static_cast<int>(te.cx - te.a) - 8, static_cast<int>(te.cy - te.a) - 8,
                    static_cast<int>(2 * te.a) + 16, static_cast<int>(2 * te.a) + 16);
        bb &= cv::Rect(0, 0, W, H);
        if (bb.width < 8 || bb.height < 8)
          continue;
        sf::ring::edgeImage(img, bb, P.edge_luma_weight, green);
        cv::GaussianBlur(green, blur, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
        // Both ellipses are parametrised the same way round, so the run maps to p0 -> p1.
        const double p0 = re.phaseOf(te.point(phi_range[q][0])),
                     p1 = re.phaseOf(te.point(phi_range[q][1]));
        double a0 = p0, a1 = p1;
        while (a1 <= a0)
          a1 += 2 * CV_PI;
        subpixelEdgesAlongEllipse(blur, bb.tl(), re, a0, a1, nullptr, P.edges, rs[q]);
      }
      if (rs[0].size() >= 20 && rs[1].size() >= 20) {
        const std::vector<cv::Point2d> *ps[2] = {&rs[0], &rs[1]};
        const int sd[2] = {-1, 1};
        BandModel init0;
        init0.center = t.center;
        init0.normal = t.normal;
        BandFitResult fr2;
        if (fitter.fit(ps, sd, cam, R, w, init0, P.band_fit, fr2))
          for (int q = 0; q < 2; ++q)
            rep_search_edge.add(
                std::hypot(fr2.edges[q].cx - t.edges[q].cx, fr2.edges[q].cy - t.edges[q].cy));
      }
    }
    double sb_e[2] = {NAN, NAN};
    if (sub[0].size() >= 20 && sub[1].size() >= 20) {
      const std::vector<cv::Point2d> *ps[2] = {&sub[0], &sub[1]};
      if (fitter.fit(ps, side, cam, R, w, init, P.band_fit, f)) {
        for (int q = 0; q < 2; ++q) {
          sb_e[q] = std::hypot(f.edges[q].cx - t.edges[q].cx, f.edges[q].cy - t.edges[q].cy);
          sub_edge.add(sb_e[q]);
        }
        sub_center_mm.add(cv::norm(f.model.center - t.center));
        sub_normal_deg.add(axisAngleDeg(f.model.normal, t.normal));
        sub_true_iter.add(f.iterations);
      }
      // From the detector's pose instead of the truth (no bend): does the start matter?
      BandModel dinit;
      dinit.center = d.center;
      dinit.normal = d.normal.dot(t.normal) >= 0 ? d.normal : -d.normal;
      if (cv::norm(d.center) > 0 && fitter.fit(ps, side, cam, R, w, dinit, P.band_fit, f)) {
        for (int q = 0; q < 2; ++q)
          sub_det_edge.add(
              std::hypot(f.edges[q].cx - t.edges[q].cx, f.edges[q].cy - t.edges[q].cy));
        sub_det_iter.add(f.iterations);
      }
    }
    for (int k = 0; k < 3; ++k) {
      if (silcut[k][0].size() < 20 || silcut[k][1].size() < 20)
        continue;
      const std::vector<cv::Point2d> *ps[2] = {&silcut[k][0], &silcut[k][1]};
      if (fitter.fit(ps, side, cam, R, w, init, P.band_fit, f)) {
        for (int q = 0; q < 2; ++q)
          silcut_edge[k].add(
              std::hypot(f.edges[q].cx - t.edges[q].cx, f.edges[q].cy - t.edges[q].cy));
        silcut_normal[k].add(axisAngleDeg(f.model.normal, t.normal));
      }
    }
    for (int k = 0; k < 3; ++k) {
      if (part[k][0].size() < 20 || part[k][1].size() < 20)
        continue;
      const std::vector<cv::Point2d> *ps[2] = {&part[k][0], &part[k][1]};
      if (fitter.fit(ps, side, cam, R, w, init, P.band_fit, f)) {
        for (int q = 0; q < 2; ++q)
          part_edge[k].add(
              std::hypot(f.edges[q].cx - t.edges[q].cx, f.edges[q].cy - t.edges[q].cy));
        part_normal[k].add(axisAngleDeg(f.model.normal, t.normal));
        if (k != 1)
          predictEdgeVariance(ps, cam, R, w, f, P.band_fit, k == 0 ? 0 : 1);
      }
    }
    // The edges' own predictions (both edges of the model); NAN when the fit above failed.
    const double pred = std::max(last_pred[0], last_pred[1]),
                 pred_hf = std::max(last_pred_hf[0], last_pred_hf[1]);
    for (int e = 0; e < std::min(2, d.n_edges); ++e)
      records.push_back({rep_err[e], pred, pred_hf, t.edges[0].b / t.edges[0].a});
    if (verbose)
      std::printf("HALFARC ring=%d z=%.1f b/a=%.3f arc=%zu/%zu exact-fit edge err %.3f %.3f px "
                  "subpx-fit %.3f %.3f px point bias %.3f %.3f px reported centre err %.3f mm "
                  "normal %.2f deg predicted edge sigma %.3f %.3f px\n",
                  t.index, cv::norm(t.center), t.edges[0].b / t.edges[0].a, exact[0].size(),
                  exact[1].size(), ex_e[0], ex_e[1], sb_e[0], sb_e[1], pt_mean[0], pt_mean[1],
                  cv::norm(d.center - t.center), axisAngleDeg(d.normal, t.normal), last_pred[0],
                  last_pred[1]);
  }

  void print() const {
    std::printf("\nHalf-arc diagnosis (RING_BENCH_HALFARC):\n");
    std::printf("| quantity | mean | RMS | n |\n|---|---|---|---|\n");
    auto row = [](const char *name, const Acc &a) {
      std::printf("| %s | %.4f | %.4f | %zu |\n", name, a.mean(), a.rms(), a.n);
    };
    row("reported edge centre error (px)", total);
    row("  along the arm axis, + towards the tip (px)", along);
    row("  across the axis, + towards the visible side (px)", across);
    row("  along the arm axis, + towards the visible side (px)", along_vis);
    row("model check: exact points, edge centre error (px)", exact_edge);
    row("model check: 3-D centre error (mm)", exact_center_mm);
    row("model check: normal error (deg)", exact_normal_deg);
    row("sub-pixel points from the true conics: fit edge centre error (px)", sub_edge);
    row("  3-D centre error (mm)", sub_center_mm);
    row("  normal error (deg)", sub_normal_deg);
    row("  band-fit iterations", sub_true_iter);
    row("  the same points, fit started from the reported pose: edge centre error (px)",
        sub_det_edge);
    row("  band-fit iterations", sub_det_iter);
    row("points searched along the reported edge ellipses, fit from the truth: edge centre "
        "error (px)",
        rep_search_edge);
    const char *pn[3] = {"true foot points + measured offsets", "  + offsets smoothed over +-15",
                         "  + offsets minus smoothed (high-frequency part)"};
    for (int k = 0; k < 3; ++k) {
      char name[128];
      std::snprintf(name, sizeof name, "%s: edge centre error (px)", pn[k]);
      row(name, part_edge[k]);
      std::snprintf(name, sizeof name, "%s: normal error (deg)", pn[k]);
      row(name, part_normal[k]);
      std::snprintf(name, sizeof name, "%s: the offsets (px)", pn[k]);
      row(name, part_off[k]);
    }
    for (int k = 0; k < 3; ++k) {
      char name[128];
      std::snprintf(name, sizeof name,
                    "sub-pixel points >= %.0f px from the silhouette: edge centre error (px)",
                    kSilCut[k]);
      row(name, silcut_edge[k]);
      std::snprintf(name, sizeof name, "  normal error (deg)");
      row(name, silcut_normal[k]);
    }
    const char *cn[2] = {"all the offsets", "their high-frequency part"};
    for (int k = 0; k < 2; ++k)
      for (int all = 0; all < 2; ++all) {
        char name[160];
        std::snprintf(name, sizeof name,
                      "predicted edge centre error from %s (normal equations, tau s^2, %s): "
                      "RMS (px); mean = mean variance (px^2)",
                      cn[k], all ? "every point" : "<= 200 points per edge");
        std::printf("| %s | %.4f | %.4f | %zu |\n", name, crb_var[k][all].mean(),
                    std::sqrt(crb_var[k][all].mean()), crb_var[k][all].n);
      }
    for (int b = 0; b < kSilBins; ++b) {
      char name[128];
      std::snprintf(name, sizeof name,
                    "point offset (px, + outside the ellipse), %d-%d px from "
                    "the silhouette",
                    2 * b, 2 * b + 2);
      row(name, sil_bins[b]);
    }
    // Which edges carry the reported RMS: split by the ring's own predicted edge sigma (its point
    // offsets through the band fit's normal equations) and by how end-on the ring is seen.
    {
      Acc lo, hi, nopred, face, side, pred_hi, pred_hi_hf, pred_lo, pred_lo_hf;
      for (const EdgeRecord &r : records) {
        (r.ba >= 0.9 ? face : side).add(r.reported);
        if (!(r.predicted >= 0))
          nopred.add(r.reported);
        else if (r.predicted <= 0.3) {
          lo.add(r.reported);
          pred_lo.add(r.predicted);
          pred_lo_hf.add(r.predicted_hf);
        } else {
          hi.add(r.reported);
          pred_hi.add(r.predicted);
          pred_hi_hf.add(r.predicted_hf);
        }
      }
      row("reported edge centre error, edges whose ring predicts sigma <= 0.3 px (px)", lo);
      row("  their predicted sigma (px)", pred_lo);
      row("  their predicted sigma from the high-frequency part (px)", pred_lo_hf);
      row("reported edge centre error, edges whose ring predicts sigma > 0.3 px (px)", hi);
      row("  their predicted sigma (px)", pred_hi);
      row("  their predicted sigma from the high-frequency part (px)", pred_hi_hf);
      row("reported edge centre error, edges without a prediction (px)", nopred);
      row("reported edge centre error, rings seen end-on (b/a >= 0.9) (px)", face);
      row("reported edge centre error, rings seen from the side (b/a < 0.9) (px)", side);
      std::vector<double> sq;
      double sum = 0;
      for (const EdgeRecord &r : records) {
        sq.push_back(r.reported * r.reported);
        sum += sq.back();
      }
      std::sort(sq.rbegin(), sq.rend());
      double top = 0;
      for (size_t i = 0; i < std::min<size_t>(10, sq.size()); ++i)
        top += sq[i];
      std::printf("| share of the reported sum of squares in the 10 worst edges | %.3f | | %zu |\n",
                  sum > 0 ? top / sum : NAN, sq.size());
    }
    row("point offset towards the band (px), all", pt_all);
    for (int b = 0; b < 5; ++b) {
      char name[96];
      std::snprintf(name, sizeof name, "  arc position %.1f-%.1f", 0.2 * b, 0.2 * b + 0.2);
      row(name, pt_bins[b]);
    }
  }
};

} // namespace sftest
