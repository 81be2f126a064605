// A small triangle rasteriser with a z-buffer for the synthetic scenes: samples at pixel centres
// (edge-based coordinates, pixel (x, y) is sampled at (x + 0.5, y + 0.5)), perspective-correct
// attribute interpolation, near-plane clipping in 3-D. Written by hand because OpenCV has no
// interpolating rasteriser and an OpenGL context is not available on a headless build machine.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace sf::synth {

// Per-pixel surface sample of the closest triangle.
struct Fragment {
  float invz;       // 1 / depth (0 = empty)
  float s;          // arc length on the arm backbone (mm) or instrument parameter
  float ang;        // angle around the tube / (2 pi), in [0, 1]
  float nx, ny, nz; // surface normal, camera frame (not renormalised)
};

struct MeshVertex {
  cv::Vec3f p; // camera frame (mm)
  float s, ang;
  cv::Vec3f n;
};

class GBuffer {
public:
  void resize(int width, int height);
  void clear(); // clears the region touched since the last clear
  int width() const { return w_; }
  int height() const { return h_; }
  uint8_t *labels() { return labels_.data(); }
  const uint8_t *labels() const { return labels_.data(); }
  Fragment *fragments() { return frags_.data(); }
  const Fragment *fragments() const { return frags_.data(); }
  cv::Rect touched() const { return touched_; }

  // Projection: pixel (edge-based) = (fx x/z + ox, fy y/z + oy).
  void setProjection(double fx, double fy, double ox, double oy) {
    fx_ = fx;
    fy_ = fy;
    ox_ = ox;
    oy_ = oy;
  }
  // Draws a triangle (any winding) with a label; clips against z = near.
  void drawTriangle(const MeshVertex &a, const MeshVertex &b, const MeshVertex &c, uint8_t label,
                    float near_z = 0.5f);

private:
  void drawProjected(const MeshVertex *v, uint8_t label);
  int w_ = 0, h_ = 0;
  double fx_ = 1, fy_ = 1, ox_ = 0, oy_ = 0;
  std::vector<uint8_t> labels_;
  std::vector<Fragment> frags_;
  cv::Rect touched_;
};

} // namespace sf::synth
