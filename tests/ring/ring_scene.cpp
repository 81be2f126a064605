#include "ring_scene.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "ring/circle_pose.h"

namespace sftest {

namespace {

struct Cyl {
  cv::Vec3d a;   // axis point (s = 0)
  cv::Vec3d dir; // unit axis
  double r, s0, s1;
  cv::Vec3d rgb; // 0..255
  double spec;
  int id;
};

// Nearest hit of the ray t*d (t > 0) with the outside of the cylinder piece.
bool hit(const Cyl &c, const cv::Vec3d &d, double &t, cv::Vec3d &nrm) {
  const cv::Vec3d w0 = -c.a;
  const double dd = d.dot(c.dir), wd = w0.dot(c.dir);
  const cv::Vec3d dp = d - dd * c.dir, wp = w0 - wd * c.dir;
  const double A = dp.dot(dp), B = 2 * wp.dot(dp), C = wp.dot(wp) - c.r * c.r;
  const double disc = B * B - 4 * A * C;
  if (A < 1e-15 || disc < 0)
    return false;
  const double t1 = (-B - std::sqrt(disc)) / (2 * A);
  if (t1 <= 0)
    return false;
  const double s = wd + t1 * dd;
  if (s < c.s0 || s > c.s1)
    return false;
  t = t1;
  const cv::Vec3d P = t1 * d;
  nrm = (P - c.a - s * c.dir) * (1.0 / c.r);
  return true;
}

cv::Vec3d rayOf(const sf::CameraModel &cam, double u, double v) {
  // Inverse of the distortion by fixed-point iteration (converges for endoscope-like lenses).
  const double xd = (u - 0.5 - cam.cx) / cam.fx, yd = (v - 0.5 - cam.cy) / cam.fy;
  double x = xd, y = yd;
  if (cam.hasDistortion())
    for (int it = 0; it < 30; ++it) {
      const cv::Point2d d = cam.distort({x, y});
      x += xd - d.x;
      y += yd - d.y;
    }
  return {x, y, 1.0};
}

struct World {
  std::vector<Cyl> cyl;
  std::vector<cv::Rect> occ;
  int nBands = 0;
  // Returns object id (-1 = tissue, -2 = occluder) and the shaded colour.
  int trace(const cv::Vec3d &d, double u, double v, cv::Vec3d &col) const {
    for (const auto &r : occ)
      if (u >= r.x && u < r.x + r.width && v >= r.y && v < r.y + r.height) {
        col = cv::Vec3d(118, 120, 126);
        return -2;
      }
    double best = 1e300;
    int id = -1;
    cv::Vec3d bn;
    const Cyl *bc = nullptr;
    for (const auto &c : cyl) {
      double t;
      cv::Vec3d n;
      if (hit(c, d, t, n) && t < best) {
        best = t;
        id = c.id;
        bn = n;
        bc = &c;
      }
    }
    if (!bc)
      return -1;
    const cv::Vec3d view = -cv::normalize(d);
    const double ndv = std::max(0.0, bn.dot(view));
    col = bc->rgb * (0.3 + 0.7 * ndv) + cv::Vec3d(255, 255, 255) * (bc->spec * std::pow(ndv, 40.0));
    return id;
  }
};

World buildWorld(const SceneParams &p) {
  World w;
  const double R = 0.5 * p.ring_diameter;
  const cv::Vec3d band(p.band_rgb[0], p.band_rgb[1], p.band_rgb[2]);
  const cv::Vec3d arm(p.arm_rgb[0], p.arm_rgb[1], p.arm_rgb[2]);
  int id = 0;
  for (const auto &r : p.rings)
    w.cyl.push_back({r.center, cv::normalize(r.normal), R, -0.5 * p.band_width, 0.5 * p.band_width,
                     band, p.specular, id++});
  w.nBands = id;
  if (p.draw_arm && !p.rings.empty()) {
    const double ra = 0.9 * R; // the ring markers stand proud of the arm
    auto seg = [&](const cv::Vec3d &a, const cv::Vec3d &b) {
      const cv::Vec3d d = b - a;
      const double l = cv::norm(d);
      if (l > 1e-9)
        w.cyl.push_back({a, d / l, ra, 0, l, arm, p.specular, 1000 + id++});
    };
    seg(p.rings.front().center - p.lead_in_mm * cv::normalize(p.rings.front().normal),
        p.rings.front().center);
    for (size_t i = 0; i + 1 < p.rings.size(); ++i)
      seg(p.rings[i].center, p.rings[i + 1].center);
    seg(p.rings.back().center,
        p.rings.back().center + p.tail_mm * cv::normalize(p.rings.back().normal));
  }
  for (const auto &e : p.extras) {
    const cv::Vec3d d = e.p1 - e.p0;
    const double l = cv::norm(d);
    w.cyl.push_back({e.p0, d / l, e.radius, 0, l, cv::Vec3d(e.rgb[0], e.rgb[1], e.rgb[2]),
                     p.specular, 2000 + id++});
  }
  w.occ = p.occluders;
  return w;
}

} // namespace

std::vector<SceneRing> armRings(const cv::Vec3d &base, const cv::Vec3d &direction, int n,
                                double spacing, double bend_deg, const cv::Vec3d &bend_axis) {
  std::vector<SceneRing> out;
  cv::Vec3d c = base, d = cv::normalize(direction);
  const cv::Vec3d ax = cv::normalize(bend_axis);
  const double th = bend_deg * CV_PI / 180.0;
  for (int i = 0; i < n; ++i) {
    out.push_back({c, d});
    // Constant curvature: rotate the direction by half the bend, step, rotate by the other half.
    auto rot = [&](const cv::Vec3d &v, double a) {
      return v * std::cos(a) + ax.cross(v) * std::sin(a) + ax * (ax.dot(v)) * (1 - std::cos(a));
    };
    const cv::Vec3d mid = rot(d, 0.5 * th);
    const double chord = th > 1e-9 ? spacing * std::sin(0.5 * th) / (0.5 * th) : spacing;
    c = c + chord * mid;
    d = rot(d, th);
  }
  return out;
}

cv::Mat renderScene(const SceneParams &p, std::vector<RingTruth> *truth) {
  const sf::CameraModel &cam = p.cam;
  const int W = cam.width, H = cam.height;
  World world = buildWorld(p);
  std::mt19937 rng(p.seed);
  // Tissue: reddish, low-frequency texture, a few specular blobs.
  cv::Mat small(H / 32 + 2, W / 32 + 2, CV_32F);
  cv::randu(small, 0.78, 1.08);
  cv::theRNG().state = p.seed;
  {
    std::uniform_real_distribution<float> U(0.78f, 1.08f);
    for (int j = 0; j < small.rows; ++j)
      for (int i = 0; i < small.cols; ++i)
        small.at<float>(j, i) = U(rng);
  }
  cv::Mat tex;
  cv::resize(small, tex, cv::Size(W, H), 0, 0, cv::INTER_CUBIC);
  cv::Mat img(H, W, CV_32FC3);
  const cv::Vec3f tissue(178, 78, 66);
  for (int j = 0; j < H; ++j)
    for (int i = 0; i < W; ++i)
      img.at<cv::Vec3f>(j, i) = tissue * tex.at<float>(j, i);
  if (p.tissue_highlights) {
    std::uniform_real_distribution<double> ux(0, W), uy(0, H);
    for (int k = 0; k < 4; ++k) {
      const cv::Point c(static_cast<int>(ux(rng)), static_cast<int>(uy(rng)));
      const int r = 6 + k * 3;
      for (int j = std::max(0, c.y - 2 * r); j < std::min(H, c.y + 2 * r); ++j)
        for (int i = std::max(0, c.x - 2 * r); i < std::min(W, c.x + 2 * r); ++i) {
          const double d2 = ((i - c.x) * (i - c.x) + (j - c.y) * (j - c.y)) / double(r * r);
          const float a = static_cast<float>(std::exp(-d2 * 2));
          img.at<cv::Vec3f>(j, i) =
              img.at<cv::Vec3f>(j, i) * (1 - a) + cv::Vec3f(255, 250, 245) * a;
        }
    }
  }
  // Bounding box of the objects in the image (projected sample points, generous margin).
  cv::Rect2d bb(1e9, 1e9, -2e9, -2e9);
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (const auto &c : world.cyl) {
    cv::Vec3d u = std::abs(c.dir[0]) < 0.9 ? c.dir.cross(cv::Vec3d(1, 0, 0))
                                           : c.dir.cross(cv::Vec3d(0, 1, 0));
    u = cv::normalize(u);
    const cv::Vec3d v = c.dir.cross(u);
    for (double s : {c.s0, c.s1, 0.5 * (c.s0 + c.s1)})
      for (int k = 0; k < 24; ++k) {
        const double a = 2 * CV_PI * k / 24;
        const cv::Vec3d P = c.a + s * c.dir + c.r * (std::cos(a) * u + std::sin(a) * v);
        if (P[2] <= 1)
          continue;
        const cv::Point2d q = cam.project(cv::Point3d(P[0], P[1], P[2]));
        x0 = std::min(x0, q.x);
        y0 = std::min(y0, q.y);
        x1 = std::max(x1, q.x);
        y1 = std::max(y1, q.y);
      }
  }
  for (const auto &r : p.occluders) {
    x0 = std::min(x0, double(r.x));
    y0 = std::min(y0, double(r.y));
    x1 = std::max(x1, double(r.x + r.width));
    y1 = std::max(y1, double(r.y + r.height));
  }
  (void)bb;
  const int bx0 = std::max(0, static_cast<int>(x0) - 8),
            by0 = std::max(0, static_cast<int>(y0) - 8);
  const int bx1 = std::min(W, static_cast<int>(x1) + 9),
            by1 = std::min(H, static_cast<int>(y1) + 9);
  if (bx1 > bx0 && by1 > by0) {
    const int bw = bx1 - bx0, bh = by1 - by0;
    cv::Mat lab(bh, bw, CV_32S);
    cv::Mat col(bh, bw, CV_64FC3);
    for (int j = 0; j < bh; ++j)
      for (int i = 0; i < bw; ++i) {
        const double u = bx0 + i + 0.5, v = by0 + j + 0.5;
        cv::Vec3d c;
        lab.at<int>(j, i) = world.trace(rayOf(cam, u, v), u, v, c);
        col.at<cv::Vec3d>(j, i) = c;
      }
    const int S = std::max(1, p.supersample);
    for (int j = 0; j < bh; ++j)
      for (int i = 0; i < bw; ++i) {
        const int l = lab.at<int>(j, i);
        bool edge = false;
        for (int dj = -1; dj <= 1 && !edge; ++dj)
          for (int di = -1; di <= 1; ++di) {
            const int jj = j + dj, ii = i + di;
            if (jj >= 0 && jj < bh && ii >= 0 && ii < bw && lab.at<int>(jj, ii) != l) {
              edge = true;
              break;
            }
          }
        cv::Vec3f &px = img.at<cv::Vec3f>(by0 + j, bx0 + i);
        const cv::Vec3f bg = px;
        if (!edge) {
          if (l != -1)
            px = cv::Vec3f(col.at<cv::Vec3d>(j, i));
          continue;
        }
        cv::Vec3d acc(0, 0, 0);
        for (int sj = 0; sj < S; ++sj)
          for (int si = 0; si < S; ++si) {
            const double u = bx0 + i + (si + 0.5) / S, v = by0 + j + (sj + 0.5) / S;
            cv::Vec3d c;
            if (world.trace(rayOf(cam, u, v), u, v, c) == -1)
              c = cv::Vec3d(bg);
            acc += c;
          }
        px = cv::Vec3f(acc * (1.0 / (S * S)));
      }
  }
  // Noise and quantisation.
  std::normal_distribution<float> N(0.f, static_cast<float>(p.noise_sigma));
  cv::Mat out(H, W, CV_8UC3);
  for (int j = 0; j < H; ++j)
    for (int i = 0; i < W; ++i) {
      const cv::Vec3f v = img.at<cv::Vec3f>(j, i);
      cv::Vec3b &o = out.at<cv::Vec3b>(j, i);
      for (int k = 0; k < 3; ++k)
        o[k] = cv::saturate_cast<uchar>(v[k] + (p.noise_sigma > 0 ? N(rng) : 0.f));
    }
  if (truth) {
    truth->clear();
    const double R = 0.5 * p.ring_diameter;
    for (size_t k = 0; k < p.rings.size(); ++k) {
      const SceneRing &r = p.rings[k];
      const cv::Vec3d n = cv::normalize(r.normal);
      RingTruth t;
      sf::ring::projectCircle(cam, r.center - 0.5 * p.band_width * n, n, R, t.edges[0]);
      sf::ring::projectCircle(cam, r.center + 0.5 * p.band_width * n, n, R, t.edges[1]);
      t.projected_center = sf::ring::projectUndistorted(cam, r.center);
      cv::Vec3d u =
          std::abs(n[0]) < 0.9 ? n.cross(cv::Vec3d(1, 0, 0)) : n.cross(cv::Vec3d(0, 1, 0));
      u = cv::normalize(u);
      const cv::Vec3d v = n.cross(u);
      int vis = 0;
      for (int s = 0; s < 360; ++s) {
        const double a = 2 * CV_PI * s / 360;
        const cv::Vec3d P = r.center + R * (std::cos(a) * u + std::sin(a) * v);
        if (P[2] <= 1)
          continue;
        const cv::Point2d q = cam.project(cv::Point3d(P[0], P[1], P[2]));
        if (q.x < 0 || q.y < 0 || q.x >= W || q.y >= H)
          continue;
        // Slightly outside the surface, so the band itself is hit first when visible.
        const cv::Vec3d Pn = P + 0.01 * cv::normalize(P - r.center);
        cv::Vec3d c;
        const cv::Vec3d d = Pn * (1.0 / Pn[2]);
        if (world.trace(d, q.x, q.y, c) == static_cast<int>(k)) {
          // Front-facing part of the band, not covered by another object nearer.
          if ((P - r.center).dot(-P) > 0)
            ++vis;
        }
      }
      t.visible_fraction = vis / 360.0;
      truth->push_back(t);
    }
  }
  return out;
}

namespace {
inline void rgbToYuv(const cv::Vec3b &c, double &y, double &u, double &v, bool full_range = false) {
  const double r = c[0], g = c[1], b = c[2];
  if (full_range) { // BT.601 over 0-255 (JPEG)
    y = 0.299 * r + 0.587 * g + 0.114 * b;
    u = 128 + (b - y) / 1.772;
    v = 128 + (r - y) / 1.402;
    return;
  }
  y = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255.0;
  u = 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255.0;
  v = 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255.0;
}
inline std::uint8_t q8(double x) {
  return static_cast<std::uint8_t>(std::clamp(std::lround(x), 0L, 255L));
}
} // namespace

std::vector<std::uint8_t> toUyvy(const cv::Mat &rgb, int stride, bool filter_chroma) {
  const int W = rgb.cols, H = rgb.rows;
  std::vector<std::uint8_t> buf(static_cast<size_t>(stride) * H, 0);
  for (int j = 0; j < H; ++j)
    for (int i = 0; i + 1 < W + 1; i += 2) {
      double y0, u0, v0, y1 = 16, u1, v1;
      rgbToYuv(rgb.at<cv::Vec3b>(j, i), y0, u0, v0);
      if (i + 1 < W)
        rgbToYuv(rgb.at<cv::Vec3b>(j, i + 1), y1, u1, v1);
      if (filter_chroma) { // [1 2 1] / 4 around the even sample, edges repeated
        double yl, ul, vl, yr, ur, vr;
        rgbToYuv(rgb.at<cv::Vec3b>(j, std::max(0, i - 1)), yl, ul, vl);
        rgbToYuv(rgb.at<cv::Vec3b>(j, std::min(W - 1, i + 1)), yr, ur, vr);
        u0 = 0.25 * ul + 0.5 * u0 + 0.25 * ur;
        v0 = 0.25 * vl + 0.5 * v0 + 0.25 * vr;
      }
      std::uint8_t *p = &buf[static_cast<size_t>(j) * stride + i * 2];
      p[0] = q8(u0); // co-sited with the even sample
      p[1] = q8(y0);
      p[2] = q8(v0);
      p[3] = q8(y1);
    }
  return buf;
}

std::vector<std::uint8_t> toUyvyCentred(const cv::Mat &rgb, int stride) {
  const int W = rgb.cols, H = rgb.rows;
  std::vector<std::uint8_t> buf(static_cast<size_t>(stride) * H, 0);
  for (int j = 0; j < H; ++j)
    for (int i = 0; i < W; i += 2) {
      double y0, u0, v0, y1, u1, v1;
      rgbToYuv(rgb.at<cv::Vec3b>(j, i), y0, u0, v0);
      rgbToYuv(rgb.at<cv::Vec3b>(j, std::min(W - 1, i + 1)), y1, u1, v1);
      std::uint8_t *p = &buf[static_cast<size_t>(j) * stride + i * 2];
      p[0] = q8(0.5 * (u0 + u1)); // the pair's mean: sited between the two pixels
      p[1] = q8(y0);
      p[2] = q8(0.5 * (v0 + v1));
      p[3] = i + 1 < W ? q8(y1) : 16;
    }
  return buf;
}

static std::vector<std::uint8_t> to420(const cv::Mat &rgb, int &ys, int &cs, bool nv12,
                                       Chroma420 filter, bool full) {
  const int W = rgb.cols, H = rgb.rows, cw = (W + 1) / 2, ch = (H + 1) / 2;
  ys = (W + 3) & ~3;
  cs = nv12 ? ((2 * cw + 3) & ~3) : ((cw + 3) & ~3);
  std::vector<std::uint8_t> buf(
      static_cast<size_t>(ys) * H + static_cast<size_t>(cs) * ch * (nv12 ? 1 : 2), 0);
  for (int j = 0; j < H; ++j)
    for (int i = 0; i < W; ++i) {
      double y, u, v;
      rgbToYuv(rgb.at<cv::Vec3b>(j, i), y, u, v, full);
      buf[static_cast<size_t>(j) * ys + i] = q8(y);
    }
  std::uint8_t *up = buf.data() + static_cast<size_t>(ys) * H;
  std::uint8_t *vp = up + static_cast<size_t>(cs) * ch;
  for (int cj = 0; cj < ch; ++cj)
    for (int ci = 0; ci < cw; ++ci) {
      // Co-sited horizontally (even column), centred vertically (rows 2cj, 2cj+1).
      double su = 0, sv = 0;
      int n = 0;
      if (filter != Chroma420::Mpeg2Filtered) {
        // Box: the 2x2 mean (centred on the cell); point: the cell's top-left pixel alone.
        const int nd = filter == Chroma420::Box ? 2 : 1;
        for (int dj = 0; dj < nd; ++dj)
          for (int di = 0; di < nd; ++di) {
            double y, u, v;
            rgbToYuv(rgb.at<cv::Vec3b>(std::min(H - 1, 2 * cj + dj), std::min(W - 1, 2 * ci + di)),
                     y, u, v, full);
            su += u;
            sv += v;
            ++n;
          }
      } else {
        for (int dj = 0; dj < 2; ++dj) {
          const int j = std::min(H - 1, 2 * cj + dj), i = std::min(W - 1, 2 * ci);
          double y, u, v;
          rgbToYuv(rgb.at<cv::Vec3b>(j, i), y, u, v, full);
          // [1 2 1] horizontal filter around the even column keeps the chroma centred on it.
          double ul, vl, ur, vr;
          rgbToYuv(rgb.at<cv::Vec3b>(j, std::max(0, i - 1)), y, ul, vl, full);
          rgbToYuv(rgb.at<cv::Vec3b>(j, std::min(W - 1, i + 1)), y, ur, vr, full);
          su += 0.25 * ul + 0.5 * u + 0.25 * ur;
          sv += 0.25 * vl + 0.5 * v + 0.25 * vr;
          ++n;
        }
      }
      if (nv12) {
        up[static_cast<size_t>(cj) * cs + 2 * ci] = q8(su / n);
        up[static_cast<size_t>(cj) * cs + 2 * ci + 1] = q8(sv / n);
      } else {
        up[static_cast<size_t>(cj) * cs + ci] = q8(su / n);
        vp[static_cast<size_t>(cj) * cs + ci] = q8(sv / n);
      }
    }
  return buf;
}

std::vector<std::uint8_t> toI420(const cv::Mat &rgb, int &ys, int &cs, Chroma420 filter,
                                 bool full_range) {
  return to420(rgb, ys, cs, false, filter, full_range);
}
std::vector<std::uint8_t> toNv12(const cv::Mat &rgb, int &ys, int &cs, Chroma420 filter,
                                 bool full_range) {
  return to420(rgb, ys, cs, true, filter, full_range);
}

sf::ring::ImageView planarView(const std::vector<std::uint8_t> &buf, sf::ring::PixelLayout layout,
                               int width, int height, int ys, int cs) {
  sf::ring::ImageView v;
  v.layout = layout;
  v.width = width;
  v.height = height;
  v.plane[0] = buf.data();
  v.stride[0] = ys;
  v.plane[1] = buf.data() + static_cast<size_t>(ys) * height;
  v.stride[1] = cs;
  if (layout == sf::ring::PixelLayout::I420) {
    v.plane[2] = v.plane[1] + static_cast<size_t>(cs) * ((height + 1) / 2);
    v.stride[2] = cs;
  }
  return v;
}

sf::ring::ImageView packedView(const cv::Mat &m, sf::ring::PixelLayout layout) {
  sf::ring::ImageView v;
  v.layout = layout;
  v.width = m.cols;
  v.height = m.rows;
  v.plane[0] = m.data;
  v.stride[0] = static_cast<int>(m.step);
  return v;
}

} // namespace sftest
