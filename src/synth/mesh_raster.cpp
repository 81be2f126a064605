#include "synth/mesh_raster.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace sf::synth {

void GBuffer::resize(int width, int height) {
  w_ = width;
  h_ = height;
  labels_.assign((size_t)w_ * h_, 0);
  frags_.assign((size_t)w_ * h_, Fragment{0, 0, 0, 0, 0, 0});
  touched_ = cv::Rect();
}

void GBuffer::clear() {
  const cv::Rect r = touched_;
  for (int y = r.y; y < r.y + r.height; ++y) {
    std::memset(&labels_[(size_t)y * w_ + r.x], 0, r.width);
    std::memset((void *)&frags_[(size_t)y * w_ + r.x], 0, sizeof(Fragment) * r.width);
  }
  touched_ = cv::Rect();
}

namespace {

MeshVertex lerp(const MeshVertex &a, const MeshVertex &b, float t) {
  MeshVertex v;
  v.p = a.p + (b.p - a.p) * t;
  v.s = a.s + (b.s - a.s) * t;
  v.ang = a.ang + (b.ang - a.ang) * t;
  v.n = a.n + (b.n - a.n) * t;
  return v;
}

} // namespace

void GBuffer::drawTriangle(const MeshVertex &a, const MeshVertex &b, const MeshVertex &c,
                           uint8_t label, float near_z) {
  const MeshVertex in[3] = {a, b, c};
  int behind = 0;
  for (const MeshVertex &v : in)
    behind += v.p[2] < near_z;
  if (behind == 3)
    return;
  if (behind == 0) {
    drawProjected(in, label);
    return;
  }
  // Sutherland-Hodgman against z = near: at most 4 vertices, drawn as a fan.
  MeshVertex out[4];
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const MeshVertex &p = in[i], &q = in[(i + 1) % 3];
    const bool pin = p.p[2] >= near_z, qin = q.p[2] >= near_z;
    if (pin)
      out[n++] = p;
    if (pin != qin)
      out[n++] = lerp(p, q, (near_z - p.p[2]) / (q.p[2] - p.p[2]));
  }
  for (int i = 1; i + 1 < n; ++i) {
    const MeshVertex t[3] = {out[0], out[i], out[i + 1]};
    drawProjected(t, label);
  }
}

void GBuffer::drawProjected(const MeshVertex *v, uint8_t label) {
  float X[3], Y[3], W[3];
  for (int i = 0; i < 3; ++i) {
    W[i] = 1.0f / v[i].p[2];
    X[i] = (float)(fx_ * v[i].p[0] * W[i] + ox_);
    Y[i] = (float)(fy_ * v[i].p[1] * W[i] + oy_);
  }
  float area = (X[1] - X[0]) * (Y[2] - Y[0]) - (X[2] - X[0]) * (Y[1] - Y[0]);
  if (!(std::abs(area) > 1e-12f))
    return;
  int i1 = 1, i2 = 2;
  if (area < 0) { // make it counter-clockwise in image coordinates (y down)
    std::swap(i1, i2);
    area = -area;
  }
  const float x0 = X[0], y0 = Y[0], x1 = X[i1], y1 = Y[i1], x2 = X[i2], y2 = Y[i2];
  int minx = (int)std::floor(std::min({x0, x1, x2}) - 0.5f);
  int maxx = (int)std::ceil(std::max({x0, x1, x2}) - 0.5f);
  int miny = (int)std::floor(std::min({y0, y1, y2}) - 0.5f);
  int maxy = (int)std::ceil(std::max({y0, y1, y2}) - 0.5f);
  minx = std::max(minx, 0);
  miny = std::max(miny, 0);
  maxx = std::min(maxx, w_ - 1);
  maxy = std::min(maxy, h_ - 1);
  if (minx > maxx || miny > maxy)
    return;
  const cv::Rect box(minx, miny, maxx - minx + 1, maxy - miny + 1);
  touched_ = touched_.area() ? (touched_ | box) : box;

  // Edge functions e_k(x, y) >= 0 inside; barycentric weights = e_k / area.
  const float inv = 1.0f / area;
  const float A0 = (y1 - y2), B0 = (x2 - x1), C0 = x1 * y2 - x2 * y1; // opposite vertex 0
  const float A1 = (y2 - y0), B1 = (x0 - x2), C1 = x2 * y0 - x0 * y2; // opposite vertex i1
  const float A2 = (y0 - y1), B2 = (x1 - x0), C2 = x0 * y1 - x1 * y0; // opposite vertex i2
  // Top-left rule so that shared edges are drawn exactly once.
  auto topLeft = [](float A, float B) { return A > 0 || (A == 0 && B < 0); };
  const float b0 = topLeft(A0, B0) ? 0.f : 1e-7f, b1 = topLeft(A1, B1) ? 0.f : 1e-7f,
              b2 = topLeft(A2, B2) ? 0.f : 1e-7f;
  const MeshVertex &V0 = v[0], &V1 = v[i1], &V2 = v[i2];
  const float w0 = W[0], w1 = W[i1], w2 = W[i2];
  // Attributes divided by depth, for perspective-correct interpolation.
  const float a0[5] = {V0.s * w0, V0.ang * w0, V0.n[0] * w0, V0.n[1] * w0, V0.n[2] * w0};
  const float a1[5] = {V1.s * w1, V1.ang * w1, V1.n[0] * w1, V1.n[1] * w1, V1.n[2] * w1};
  const float a2[5] = {V2.s * w2, V2.ang * w2, V2.n[0] * w2, V2.n[1] * w2, V2.n[2] * w2};
  for (int y = miny; y <= maxy; ++y) {
    const float py = y + 0.5f;
    uint8_t *lrow = &labels_[(size_t)y * w_];
    Fragment *frow = &frags_[(size_t)y * w_];
    for (int x = minx; x <= maxx; ++x) {
      const float px = x + 0.5f;
      const float e0 = A0 * px + B0 * py + C0, e1 = A1 * px + B1 * py + C1,
                  e2 = A2 * px + B2 * py + C2;
      if (e0 < b0 || e1 < b1 || e2 < b2)
        continue;
      const float l0 = e0 * inv, l1 = e1 * inv, l2 = e2 * inv;
      const float iz = l0 * w0 + l1 * w1 + l2 * w2;
      Fragment &f = frow[x];
      if (iz <= f.invz)
        continue;
      const float z = 1.0f / iz;
      f.invz = iz;
      f.s = (l0 * a0[0] + l1 * a1[0] + l2 * a2[0]) * z;
      f.ang = (l0 * a0[1] + l1 * a1[1] + l2 * a2[1]) * z;
      f.nx = (l0 * a0[2] + l1 * a1[2] + l2 * a2[2]) * z;
      f.ny = (l0 * a0[3] + l1 * a1[3] + l2 * a2[3]) * z;
      f.nz = (l0 * a0[4] + l1 * a1[4] + l2 * a2[4]) * z;
      lrow[x] = label;
    }
  }
}

} // namespace sf::synth
