#include "svm/tube_scene.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

namespace sf {

namespace {

using V3 = cv::Vec3d;

V3 toV(const cv::Point3d &p) {
  return {p.x, p.y, p.z};
}

// Two constant-curvature arcs, starting near an image border and heading into the view.
std::vector<cv::Point3d> randomBackbone(const CameraModel &cam, const TubeSceneParams &p,
                                        std::mt19937 &rng) {
  std::uniform_real_distribution<double> u(0, 1);
  const double z0 = p.min_z + (p.max_z - p.min_z) * (0.15 + 0.7 * u(rng));
  // Start point: on a random border, slightly outside the image.
  const int side = int(u(rng) * 4) % 4;
  double px, py;
  const double w = cam.width, h = cam.height;
  switch (side) {
  case 0:
    px = -0.05 * w, py = h * (0.2 + 0.6 * u(rng));
    break;
  case 1:
    px = 1.05 * w, py = h * (0.2 + 0.6 * u(rng));
    break;
  case 2:
    px = w * (0.2 + 0.6 * u(rng)), py = -0.05 * h;
    break;
  default:
    px = w * (0.2 + 0.6 * u(rng)), py = 1.05 * h;
    break;
  }
  V3 pos((px - cam.cx) / cam.fx * z0, (py - cam.cy) / cam.fy * z0, z0);
  // Head towards a point near the image centre, with a small depth slope.
  const double tx = w * (0.3 + 0.4 * u(rng)), ty = h * (0.3 + 0.4 * u(rng));
  V3 target((tx - cam.cx) / cam.fx * z0, (ty - cam.cy) / cam.fy * z0, z0);
  V3 t = target - pos;
  t[2] = cv::norm(t) * (u(rng) - 0.5) * 0.3;
  t = cv::normalize(t);
  const double len = 45 + 40 * u(rng);
  std::vector<cv::Point3d> out;
  const double ds = 1.0;
  for (int seg = 0; seg < 2; ++seg) {
    const double kappa = (u(rng) - 0.3) / 50.0; // up to ~1/70 mm^-1, either side
    const double phi = u(rng) * 2 * CV_PI;
    // Bending direction: perpendicular to t, at angle phi around it.
    V3 a = std::abs(t[2]) < 0.9 ? V3(0, 0, 1) : V3(1, 0, 0);
    V3 n1 = cv::normalize(a - t * t.dot(a)), n2 = t.cross(n1);
    V3 n = std::cos(phi) * n1 + std::sin(phi) * n2;
    // Keep the bend mostly in the image plane so the arm stays within the depth range.
    n[2] *= 0.3;
    n = cv::normalize(n - t * t.dot(n));
    const int steps = int(0.5 * len / ds);
    for (int k = 0; k < steps; ++k) {
      out.push_back({pos[0], pos[1], pos[2]});
      // Rotate the tangent towards n by kappa*ds (exact arc step).
      const double th = kappa * ds;
      const V3 nt = std::cos(th) * t + std::sin(th) * n;
      n = std::cos(th) * n - std::sin(th) * t;
      pos += ds * (t + nt) * 0.5;
      t = cv::normalize(nt);
    }
  }
  out.push_back({pos[0], pos[1], pos[2]});
  return out;
}

cv::Mat noiseField(int w, int h, std::mt19937 &rng, int octaves, double base_cell) {
  cv::Mat acc(h, w, CV_32F, cv::Scalar(0));
  std::normal_distribution<float> nd(0, 1);
  double amp = 1, cell = base_cell, norm = 0;
  for (int o = 0; o < octaves; ++o) {
    const int gw = std::max(2, int(w / cell) + 2), gh = std::max(2, int(h / cell) + 2);
    cv::Mat g(gh, gw, CV_32F);
    for (int y = 0; y < gh; ++y)
      for (int x = 0; x < gw; ++x)
        g.at<float>(y, x) = nd(rng);
    cv::Mat up;
    cv::resize(g, up, cv::Size(int(gw * cell), int(gh * cell)), 0, 0, cv::INTER_CUBIC);
    acc += amp * up(cv::Rect(0, 0, w, h));
    norm += amp * amp;
    amp *= 0.55;
    cell *= 0.5;
    if (cell < 1.5)
      break;
  }
  return acc / std::sqrt(norm);
}

} // namespace

TubeScene renderTubeScene(const TubeSceneParams &p) {
  std::mt19937 rng(p.seed * 7919u + 17u);
  std::uniform_real_distribution<double> u(0, 1);
  TubeScene s;
  s.camera = CameraModel::fromFov(p.width, p.height, p.hfov_deg);
  s.diameter_mm = p.diameter_mm;
  const int W = p.width, H = p.height;
  const double scale = W / 640.0;

  // Appearance family: tissue hue/brightness, arm albedo, light gain.
  const int style = p.style;
  const cv::Vec3d tissue_base = style % 3 == 0   ? cv::Vec3d(70, 80, 190)
                                : style % 3 == 1 ? cv::Vec3d(95, 110, 205)
                                                 : cv::Vec3d(55, 60, 150);
  const cv::Vec3d tissue_dark(40, 35, 120);
  const cv::Vec3d arm_albedo = style % 2 == 0 ? cv::Vec3d(200, 198, 192) : cv::Vec3d(175, 185, 200);
  // Style 5 (held out of the default model's training) is also dimmer than the others.
  const double light = (0.8 + 0.35 * u(rng)) * (style == 5 ? 0.7 : 1.0);

  // Tissue: multi-octave noise in brightness and hue, vessels, vignetting, a few highlights.
  cv::Mat n1 = noiseField(W, H, rng, 5, 90 * scale), n2 = noiseField(W, H, rng, 4, 40 * scale);
  cv::Mat vessels(H, W, CV_32F, cv::Scalar(0));
  const int nv = 4 + int(u(rng) * 5);
  for (int v = 0; v < nv; ++v) {
    std::vector<cv::Point> pts;
    cv::Point2d q(u(rng) * W, u(rng) * H);
    double ang = u(rng) * 2 * CV_PI;
    for (int k = 0; k < 30; ++k) {
      pts.emplace_back(int(q.x), int(q.y));
      ang += (u(rng) - 0.5) * 0.6;
      q += cv::Point2d(std::cos(ang), std::sin(ang)) * (15 * scale);
    }
    cv::polylines(vessels, pts, false, cv::Scalar(0.5 + 0.5 * u(rng)),
                  std::max(1, int((1 + 3 * u(rng)) * scale)), cv::LINE_AA);
  }
  cv::GaussianBlur(vessels, vessels, cv::Size(0, 0), 1.2 * scale);
  s.image.create(H, W, CV_8UC3);
  cv::Mat shade(H, W, CV_32F);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double dx = (x - 0.5 * W) / W, dy = (y - 0.5 * H) / W;
      shade.at<float>(y, x) = float(light * (1.0 - 0.9 * (dx * dx + dy * dy)));
    }
  for (int y = 0; y < H; ++y) {
    cv::Vec3b *row = s.image.ptr<cv::Vec3b>(y);
    for (int x = 0; x < W; ++x) {
      const double a = n1.at<float>(y, x), b = n2.at<float>(y, x), v = vessels.at<float>(y, x);
      cv::Vec3d c = tissue_base * (1 + 0.18 * a) + cv::Vec3d(8, 4, -6) * b;
      c = c * (1 - v) + tissue_dark * v;
      c *= shade.at<float>(y, x);
      for (int k = 0; k < 3; ++k)
        row[x][k] = cv::saturate_cast<uchar>(c[k]);
    }
  }
  const int nspec = int(u(rng) * 6);
  for (int k = 0; k < nspec; ++k) {
    cv::Mat blob(H, W, CV_8UC3, cv::Scalar(0));
    cv::ellipse(blob, cv::Point(int(u(rng) * W), int(u(rng) * H)),
                cv::Size(int((3 + 8 * u(rng)) * scale), int((2 + 4 * u(rng)) * scale)),
                u(rng) * 180, 0, 360, cv::Scalar(255, 255, 255), -1, cv::LINE_AA);
    cv::GaussianBlur(blob, blob, cv::Size(0, 0), 1.5 * scale);
    cv::add(s.image, blob, s.image);
  }

  s.mask.create(H, W, CV_8UC1);
  s.mask.setTo(0);
  if (p.arm) {
    s.backbone = p.backbone.empty() ? randomBackbone(s.camera, p, rng) : p.backbone;
    const double R = 0.5 * p.diameter_mm;
    const int nseg = int(s.backbone.size()) - 1;
    std::vector<V3> A(nseg), B(nseg);
    std::vector<double> s0(nseg + 1, 0.0);
    for (int k = 0; k < nseg; ++k) {
      A[k] = toV(s.backbone[k]);
      B[k] = toV(s.backbone[k + 1]);
      s0[k + 1] = s0[k] + cv::norm(B[k] - A[k]);
    }
    const double total_len = s0[nseg];
    // Projected bounding box of the tube.
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    for (const auto &b : s.backbone) {
      if (b.z <= R)
        continue;
      const cv::Point2d q = s.camera.project(b);
      const double r = s.camera.fx * R / (b.z - R) + 2;
      x0 = std::min(x0, q.x - r), x1 = std::max(x1, q.x + r);
      y0 = std::min(y0, q.y - r), y1 = std::max(y1, q.y + r);
    }
    const int bx0 = std::max(0, int(x0)), bx1 = std::min(W, int(x1) + 1);
    const int by0 = std::max(0, int(y0)), by1 = std::min(H, int(y1) + 1);
    std::vector<double> ring_s;
    if (p.rings)
      ring_s = {4.0, 0.5 * total_len, total_len - 3.0};
    const double ring_w = 3.0;
    for (int y = by0; y < by1; ++y) {
      cv::Vec3b *row = s.image.ptr<cv::Vec3b>(y);
      uchar *mrow = s.mask.ptr<uchar>(y);
      for (int x = bx0; x < bx1; ++x) {
        const V3 r = cv::normalize(
            V3((x - s.camera.cx) / s.camera.fx, (y - s.camera.cy) / s.camera.fy, 1.0));
        double best_t = 1e18, best_sarc = 0;
        V3 best_q;
        for (int k = 0; k < nseg; ++k) {
          // Closest point of segment k to the ray (origin 0, direction r).
          const V3 d = B[k] - A[k];
          const double dd = d.dot(d), rd = r.dot(d), ra = r.dot(A[k]), da = d.dot(A[k]);
          const double den = dd - rd * rd;
          double tt = den > 1e-12 ? (rd * ra - da) / den : 0.0;
          tt = std::clamp(tt, 0.0, 1.0);
          const V3 q = A[k] + tt * d;
          const double along = r.dot(q);
          const double perp2 = q.dot(q) - along * along;
          if (perp2 > R * R || along <= 0)
            continue;
          const double th = along - std::sqrt(R * R - perp2);
          if (th < best_t) {
            best_t = th;
            best_q = q;
            best_sarc = s0[k] + tt * std::sqrt(dd);
          }
        }
        if (best_t > 1e17)
          continue;
        mrow[x] = 255;
        const V3 hit = best_t * r;
        const V3 nrm = cv::normalize(hit - best_q);
        const double lam = std::max(0.0, -nrm.dot(r));
        bool ring = false;
        for (double rs : ring_s)
          ring |= std::abs(best_sarc - rs) < 0.5 * ring_w;
        cv::Vec3d alb = ring ? cv::Vec3d(60, 165, 45) : arm_albedo;
        if (!ring) {
          // Braided sleeve: two helices crossing.
          const double phi = std::atan2(nrm.dot(V3(0, 0, 1).cross(r)), nrm[2]);
          const double br = std::cos(2 * CV_PI * (best_sarc / 2.5 + 3 * phi / (2 * CV_PI))) *
                            std::cos(2 * CV_PI * (best_sarc / 2.5 - 3 * phi / (2 * CV_PI)));
          alb *= 0.88 + 0.12 * br;
        }
        const double spec = std::pow(lam, 60.0) * 110;
        const cv::Vec3d c = alb * (light * (0.2 + 0.8 * lam)) + cv::Vec3d(spec, spec, spec);
        for (int k = 0; k < 3; ++k)
          row[x][k] = cv::saturate_cast<uchar>(c[k]);
      }
    }
  }
  // Optics blur and sensor noise.
  cv::GaussianBlur(s.image, s.image, cv::Size(3, 3), 0.6 * scale);
  if (p.noise_sigma > 0) {
    cv::Mat noise(H, W, CV_16SC3);
    cv::RNG noise_rng(p.seed * 2654435761u + 1);
    noise_rng.fill(noise, cv::RNG::NORMAL, 0, p.noise_sigma);
    cv::Mat img16;
    s.image.convertTo(img16, CV_16SC3);
    img16 += noise;
    img16.convertTo(s.image, CV_8UC3);
  }
  return s;
}

} // namespace sf
