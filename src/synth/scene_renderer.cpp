#include "synth/scene_renderer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include "synth/mesh_raster.h"
#include "synth/tissue_texture.h"

namespace sf::synth {

namespace {

constexpr int kGrid = 16;        // background ray-casting grid (px)
constexpr int kAround = 72;      // tube vertices around the circumference
constexpr double kRowStep = 1.5; // tube vertex rows along the backbone (mm)
constexpr int kCapRows = 8;
constexpr size_t kNoiseTable = 1u << 22;

inline uint32_t lerpPacked(uint32_t a, uint32_t b, uint32_t f) {
  const uint32_t rb = (((a & 0x00FF00FFu) * (256 - f) + (b & 0x00FF00FFu) * f) >> 8) & 0x00FF00FFu;
  const uint32_t ga =
      ((((a >> 8) & 0x00FF00FFu) * (256 - f) + ((b >> 8) & 0x00FF00FFu) * f) >> 8) & 0x00FF00FFu;
  return rb | (ga << 8);
}

inline uint8_t sat8(float v) {
  return (uint8_t)(v >= 255.f ? 255 : (v <= 0.f ? 0 : (int)(v + 0.5f)));
}

struct PowTable {
  std::array<float, 1025> v;
  void build(double n) {
    for (int i = 0; i <= 1024; ++i)
      v[i] = (float)std::pow(i / 1024.0, n);
  }
  float operator()(float x) const { return v[(int)(std::clamp(x, 0.f, 1.f) * 1024.f)]; }
};

struct Fold {
  double kx, ky, phase;
};

} // namespace

struct SceneRenderer::Impl {
  Scene scene;
  CameraModel cam;
  bool ok = false;
  int W = 0, H = 0;
  // Canvas (undistorted rendering): pixel = (fx x/z + ox, fy y/z + oy), edge-based.
  int cw = 0, ch = 0;
  double fx = 1, fy = 1, ox = 0, oy = 0;
  bool distorted = false;
  cv::Mat map1, map2; // output pixel -> canvas (fixed point maps)
  GBuffer gb;
  cv::Mat3b color, diffuse;
  cv::Mat3w accum, accum_diffuse;
  TissueTexture tissue;
  cv::Mat1f braid;
  int braid_around = 24;
  std::vector<uint8_t> noise_pos, noise_neg; // positive and negative parts (saturating SIMD)
  PowTable pow_sleeve, pow_ring, pow_inst;
  // Tissue wall frame (sf_base) and folds.
  cv::Vec3d tQ, te1, te2, tm;
  Fold folds[3];
  std::vector<cv::Vec4f> grid; // tu, tv, diffuse factor, specular factor
  int gw = 0, gh = 0;
  std::vector<MeshVertex> verts;
  struct Pending {
    int idx;
    cv::Vec3b col, dif;
    uint8_t label;
  };
  std::vector<Pending> pending;

  // Per-render geometry (camera frame).
  SceneState state;
  RigidTransform Tcb; // sf_base -> camera coordinates
  double radius = 7;
  struct BandConic {
    cv::Matx33d C[2];
    int sigma[2];
    bool valid[2];
  };
  std::vector<BandConic> bands;
  // Backbone in the camera frame at nodes (every connector is a node) for fast, trig-free
  // evaluation by cubic Hermite interpolation (error < 1e-6 mm).
  std::vector<double> tab_s;
  std::vector<cv::Vec3d> tab_c, tab_t;
  void buildBackboneTable();
  void backboneAt(double s, cv::Vec3d &c, cv::Vec3d &t) const;
  std::array<double, kAround + 1> cos_tab, sin_tab;

  void configure(const Scene &s, int w, int h, const CameraModel *override_cam);
  void renderGeometry(double t, double exposure, bool want_diffuse);
  void buildArm();
  void buildInstrument();
  void shadeForeground(double exposure, bool want_diffuse);
  void renderBackground(double exposure, bool want_diffuse);
  template <bool kDiffuse> void backgroundPixels();
  std::vector<cv::Vec4f> rowbuf;
  void antiAlias(bool want_diffuse);
  double armSignedDistance(double u, double v, double s0) const;
  double rayTubeDistance(double u, double v, double &s) const;
  double rayInstrumentDistance(double u, double v) const;
  double instrumentSignedDistance(double u, double v) const;
  double bandSignedDistance(int k, double u, double v, double z0, double s0) const;
  bool exactHit(double u, double v, double z0, double s0, double &s_hit) const;
  double signedDistance(int idx, uint8_t lp, int qidx, uint8_t lq) const;
  void addNoise(cv::Mat &bgr, uint64_t index) const;
  FrameTruth computeTruth(uint64_t index, double t, double exposure, bool is_long,
                          bool with_visibility) const;
  cv::Vec3d rayDir(double u, double v) const { return {(u - ox) / fx, (v - oy) / fy, 1.0}; }
};

SceneRenderer::SceneRenderer() : impl_(new Impl) {}
SceneRenderer::~SceneRenderer() = default;
bool SceneRenderer::configured() const {
  return impl_->ok;
}
const Scene &SceneRenderer::scene() const {
  return impl_->scene;
}
const CameraModel &SceneRenderer::camera() const {
  return impl_->cam;
}
int SceneRenderer::width() const {
  return impl_->W;
}
int SceneRenderer::height() const {
  return impl_->H;
}

void SceneRenderer::configure(const Scene &scene, int width, int height,
                              const CameraModel *camera) {
  impl_->configure(scene, width, height, camera);
}

void SceneRenderer::Impl::configure(const Scene &s, int w, int h, const CameraModel *ocam) {
  ok = false;
  if (w < 1 || h < 1 || w > 16384 || h > 16384)
    throw std::runtime_error("frame size " + std::to_string(w) + "x" + std::to_string(h) +
                             " is not supported (1 to 16384 pixels each way)");
  validateScene(s);
  scene = s;
  W = w;
  H = h;
  if (ocam) {
    cam = *ocam;
  } else if (!s.camera.calibration.empty()) {
    cam = loadCameraModel(s.camera.calibration);
    if (cam.width > 0 && cam.height > 0 && (cam.width != w || cam.height != h))
      throw std::runtime_error("camera.calibration: " + s.camera.calibration + " is for " +
                               std::to_string(cam.width) + "x" + std::to_string(cam.height) +
                               " but the frame is " + std::to_string(w) + "x" + std::to_string(h));
  } else {
    cam = CameraModel::fromFov(w, h, s.camera.hfov_deg);
    cam.dist = s.camera.distortion;
  }
  cam.width = w;
  cam.height = h;
  fx = cam.fx;
  fy = cam.fy;
  distorted = cam.hasDistortion();
  if (!distorted) {
    cw = w;
    ch = h;
    ox = cam.cx + 0.5;
    oy = cam.cy + 0.5;
    map1.release();
    map2.release();
  } else {
    // Undistorted position of every output pixel centre; the canvas covers all of them.
    std::vector<cv::Point2f> in((size_t)w * h), out;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        in[(size_t)y * w + x] = cv::Point2f(x + 0.5f, y + 0.5f);
    cam.undistortPixels(in, out);
    float x0 = 1e9f, y0 = 1e9f, x1 = -1e9f, y1 = -1e9f;
    for (const auto &p : out) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y))
        throw std::runtime_error("camera.distortion: the distortion model cannot be inverted "
                                 "over the image");
      x0 = std::min(x0, p.x);
      y0 = std::min(y0, p.y);
      x1 = std::max(x1, p.x);
      y1 = std::max(y1, p.y);
    }
    x0 = std::floor(x0) - 2;
    y0 = std::floor(y0) - 2;
    x1 = std::ceil(x1) + 2;
    y1 = std::ceil(y1) + 2;
    if (x1 - x0 > 3.0 * w + 8 || y1 - y0 > 3.0 * h + 8)
      throw std::runtime_error("camera.distortion: the undistorted image would be more than 3 "
                               "times the frame size (distortion too strong)");
    cw = (int)(x1 - x0);
    ch = (int)(y1 - y0);
    ox = cam.cx + 0.5 - x0;
    oy = cam.cy + 0.5 - y0;
    cv::Mat mx(h, w, CV_32F), my(h, w, CV_32F);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const cv::Point2f &p = out[(size_t)y * w + x];
        mx.at<float>(y, x) = p.x - x0 - 0.5f; // canvas centre-based coordinates for remap
        my.at<float>(y, x) = p.y - y0 - 0.5f;
      }
    cv::convertMaps(mx, my, map1, map2, CV_16SC2);
  }
  gb.resize(cw, ch);
  gb.setProjection(fx, fy, ox, oy);
  color.create(ch, cw);
  diffuse.create(ch, cw);
  tissue = makeTissueTexture(s.tissue, s.seed);
  braid = makeBraidTexture(s.arm, s.seed);
  braid_around = std::max(4, (int)std::lround(CV_PI * s.arm.diameter / s.arm.braid_pitch));
  pow_sleeve.build(s.arm.sleeve_shininess);
  pow_ring.build(s.arm.ring_shininess);
  pow_inst.build(s.instrument.shininess);

  // Gaussian noise table in DN (integer: adding it to integer DN equals rounding v + noise).
  std::vector<int8_t> noise(kNoiseTable);
  uint64_t st = mix64(s.seed ^ 0xA5A5A5A5ull);
  for (size_t i = 0; i < kNoiseTable; i += 2) {
    st = mix64(st);
    const double u1 = ((st >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    st = mix64(st);
    const double u2 = (st >> 11) * (1.0 / 9007199254740992.0);
    const double rr = std::sqrt(-2.0 * std::log(u1)) * s.sensor.noise_sigma;
    noise[i] = (int8_t)std::clamp((int)std::lround(rr * std::cos(2 * CV_PI * u2)), -127, 127);
    noise[i + 1] = (int8_t)std::clamp((int)std::lround(rr * std::sin(2 * CV_PI * u2)), -127, 127);
  }

  noise_pos.resize(kNoiseTable);
  noise_neg.resize(kNoiseTable);
  for (size_t i = 0; i < kNoiseTable; ++i) {
    noise_pos[i] = (uint8_t)std::max<int>(0, noise[i]);
    noise_neg[i] = (uint8_t)std::max<int>(0, -noise[i]);
  }

  // The tissue wall: centred on the initial optical axis, facing the camera.
  const RigidTransform c0 = lookAt(s.camera.position, s.camera.target, s.camera.up);
  te1 = {c0.R(0, 0), c0.R(1, 0), c0.R(2, 0)};
  te2 = {c0.R(0, 1), c0.R(1, 1), c0.R(2, 1)};
  const cv::Vec3d z0(c0.R(0, 2), c0.R(1, 2), c0.R(2, 2));
  tm = -z0;
  tQ = c0.t + s.tissue.distance * z0;
  for (int i = 0; i < 3; ++i) {
    const double a = 2 * CV_PI * seededUnit(s.seed, 500 + i);
    const double k =
        2 * CV_PI / (s.tissue.fold_wavelength * (0.7 + 0.6 * seededUnit(s.seed, 510 + i)));
    folds[i] = {k * std::cos(a), k * std::sin(a), 2 * CV_PI * seededUnit(s.seed, 520 + i)};
  }
  for (int j = 0; j <= kAround; ++j) {
    cos_tab[j] = std::cos(2 * CV_PI * j / kAround);
    sin_tab[j] = std::sin(2 * CV_PI * j / kAround);
  }
  gw = cw / kGrid + 2;
  gh = ch / kGrid + 2;
  grid.resize((size_t)gw * gh);
  ok = true;
}

void SceneRenderer::setExposure(double exposure) {
  impl_->scene.sensor.exposure = exposure;
}

double SceneRenderer::frameExposure(uint64_t index, bool *is_long) const {
  const SensorSpec &s = impl_->scene.sensor;
  const bool lng = !s.alternate || (index % 2 == 0);
  if (is_long)
    *is_long = s.alternate && lng;
  return lng ? s.exposure : s.exposure / s.exposure_ratio;
}

// ------------------------------------------------------------------ geometry

void SceneRenderer::Impl::buildArm() {
  const PccBackbone &bb = state.actual;
  const double r = radius;
  const double w = scene.arm.ring_width;
  std::vector<double> rows;
  for (double s = bb.sMin(); s < bb.sMax(); s += kRowStep)
    rows.push_back(s);
  rows.push_back(bb.sMax());
  for (size_t i = 0; i <= bb.segmentCount(); ++i)
    for (double e : {bb.connectorS(i) - 0.5 * w, bb.connectorS(i) + 0.5 * w})
      if (e > bb.sMin() && e < bb.sMax())
        rows.push_back(e);
  std::sort(rows.begin(), rows.end());
  rows.erase(std::unique(rows.begin(), rows.end(),
                         [](double a, double b) { return std::abs(a - b) < 1e-6; }),
             rows.end());

  const int NA = kAround + 1;
  const cv::Matx33d Rc = Tcb.R;
  auto ringRow = [&](const cv::Vec3d &c, const cv::Vec3d &n1, const cv::Vec3d &n2,
                     const cv::Vec3d &t, double rad, double along, double s) {
    for (int j = 0; j < NA; ++j) {
      const cv::Vec3d radial = cos_tab[j] * n1 + sin_tab[j] * n2;
      const cv::Vec3d p = c + rad * radial;
      const double cr = rad / r; // cos of the cap angle (1 on the tube)
      const cv::Vec3d n = cr * radial + along * t;
      verts.push_back({cv::Vec3f(p), (float)s, (float)j / kAround, cv::Vec3f(n)});
    }
  };
  verts.clear();
  std::vector<uint8_t> row_label;
  auto frameCam = [&](double s, cv::Vec3d &c, cv::Vec3d &n1, cv::Vec3d &n2, cv::Vec3d &t) {
    const BackboneFrame f = bb.frame(s);
    c = Tcb.apply(f.p);
    n1 = Rc * f.n1();
    n2 = Rc * f.n2();
    t = Rc * f.tangent();
  };
  cv::Vec3d c, n1, n2, t;
  // Base cap (pole first), the tube, then the tip cap.
  frameCam(bb.sMin(), c, n1, n2, t);
  for (int m = kCapRows; m >= 1; --m) {
    const double a = 0.5 * CV_PI * m / kCapRows;
    ringRow(c - r * std::sin(a) * t, n1, n2, t, r * std::cos(a), -std::sin(a), bb.sMin());
    row_label.push_back(kLabelSleeve);
  }
  for (double s : rows) {
    frameCam(s, c, n1, n2, t);
    ringRow(c, n1, n2, t, r, 0.0, s);
    row_label.push_back(kLabelSleeve);
  }
  frameCam(bb.sMax(), c, n1, n2, t);
  for (int m = 1; m <= kCapRows; ++m) {
    const double a = 0.5 * CV_PI * m / kCapRows;
    ringRow(c + r * std::sin(a) * t, n1, n2, t, r * std::cos(a), std::sin(a), bb.sMax());
    row_label.push_back(kLabelSleeve);
  }
  const int nrows = (int)row_label.size();
  for (int i = 0; i + 1 < nrows; ++i) {
    const MeshVertex *A = &verts[(size_t)i * NA], *B = &verts[(size_t)(i + 1) * NA];
    uint8_t label = kLabelSleeve;
    if (i >= kCapRows - 1 && i < kCapRows - 1 + (int)rows.size()) {
      const double mid = 0.5 * (A[0].s + B[0].s);
      for (size_t k = 0; k <= bb.segmentCount(); ++k)
        if (std::abs(mid - bb.connectorS(k)) < 0.5 * w)
          label = (uint8_t)(kLabelRingBase + k);
    }
    for (int j = 0; j < kAround; ++j) {
      const MeshVertex &a = A[j], &b = A[j + 1], &cc = B[j + 1], &d = B[j];
      // Back-face culling: skip quads whose four normals all face away from the camera.
      if (a.n.dot(a.p) > 0 && b.n.dot(b.p) > 0 && cc.n.dot(cc.p) > 0 && d.n.dot(d.p) > 0)
        continue;
      gb.drawTriangle(a, b, cc, label);
      gb.drawTriangle(a, cc, d, label);
    }
  }
}

void SceneRenderer::Impl::buildInstrument() {
  const InstrumentSpec &in = scene.instrument;
  const double r = 0.5 * in.diameter;
  const cv::Vec3d T = Tcb.apply(state.instrument_tip);
  const cv::Vec3d d = Tcb.R * state.instrument_dir;
  cv::Vec3d n1 = d.cross(cv::Vec3d(0, 0, 1));
  if (cv::norm(n1) < 1e-6)
    n1 = d.cross(cv::Vec3d(1, 0, 0));
  n1 = cv::normalize(n1);
  const cv::Vec3d n2 = d.cross(n1);
  const int NA = 49;
  verts.clear();
  std::vector<double> along = {0, 2, 8, 25, 60, 120, in.length};
  int nrows = 0;
  auto row = [&](const cv::Vec3d &c, double rad, double ax, double s) {
    for (int j = 0; j < NA; ++j) {
      const double th = 2 * CV_PI * j / (NA - 1);
      const cv::Vec3d radial = std::cos(th) * n1 + std::sin(th) * n2;
      const cv::Vec3d n = (rad / r) * radial - ax * d;
      verts.push_back({cv::Vec3f(c + rad * radial), (float)s, (float)j / (NA - 1), cv::Vec3f(n)});
    }
    ++nrows;
  };
  for (int m = 6; m >= 1; --m) {
    const double a = 0.5 * CV_PI * m / 6;
    row(T - r * std::sin(a) * d, r * std::cos(a), std::sin(a), 0);
  }
  for (double s : along)
    if (s <= in.length)
      row(T + s * d, r, 0, s);
  for (int i = 0; i + 1 < nrows; ++i)
    for (int j = 0; j + 1 < NA; ++j) {
      const MeshVertex &a = verts[(size_t)i * NA + j], &b = verts[(size_t)i * NA + j + 1],
                       &c = verts[(size_t)(i + 1) * NA + j + 1],
                       &e = verts[(size_t)(i + 1) * NA + j];
      if (a.n.dot(a.p) > 0 && b.n.dot(b.p) > 0 && c.n.dot(c.p) > 0 && e.n.dot(e.p) > 0)
        continue;
      gb.drawTriangle(a, b, c, kLabelInstrument);
      gb.drawTriangle(a, c, e, kLabelInstrument);
    }
}

// ------------------------------------------------------------------ shading

void SceneRenderer::Impl::shadeForeground(double exposure, bool want_diffuse) {
  const cv::Rect R = gb.touched();
  if (R.area() == 0)
    return;
  const LightSpec &L = scene.light;
  const ArmSpec &A = scene.arm;
  const InstrumentSpec &I = scene.instrument;
  const float E0 = (float)(L.intensity * exposure * 255.0);
  const float ref2 = (float)(L.reference_distance * L.reference_distance);
  const float vig = (float)L.vignetting;
  const float spec_gain = (float)L.specular;
  const float sl[3] = {(float)A.sleeve_albedo[2], (float)A.sleeve_albedo[1],
                       (float)A.sleeve_albedo[0]};
  const float rg[3] = {(float)A.ring_albedo[2], (float)A.ring_albedo[1], (float)A.ring_albedo[0]};
  const float ia[3] = {(float)I.albedo[2], (float)I.albedo[1], (float)I.albedo[0]};
  const float inv_pitch = (float)(1.0 / A.braid_pitch);
  const int bs = braid.rows;
  const uint8_t *labels = gb.labels();
  const Fragment *frags = gb.fragments();
  for (int y = R.y; y < R.y + R.height; ++y) {
    const float yn = (float)((y + 0.5 - oy) / fy);
    cv::Vec3b *crow = color[y];
    cv::Vec3b *drow = diffuse[y];
    for (int x = R.x; x < R.x + R.width; ++x) {
      const size_t idx = (size_t)y * cw + x;
      const uint8_t l = labels[idx];
      if (!l)
        continue;
      const Fragment &f = frags[idx];
      const float xn = (float)((x + 0.5 - ox) / fx);
      const float z = 1.0f / f.invz;
      const float Px = xn * z, Py = yn * z, Pz = z;
      const float d2 = Px * Px + Py * Py + Pz * Pz;
      const float invd = 1.0f / std::sqrt(d2);
      const float nl = std::sqrt(f.nx * f.nx + f.ny * f.ny + f.nz * f.nz);
      float ndl = -(f.nx * Px + f.ny * Py + f.nz * Pz) * invd / (nl > 0 ? nl : 1.f);
      ndl = std::max(ndl, 0.0f);
      const float r2 = xn * xn + yn * yn;
      const float cos4 = 1.0f / ((1.0f + r2) * (1.0f + r2));
      const float E = E0 * (ref2 / d2) * ((1.0f - vig) + vig * cos4);
      const float *alb;
      float gain = 1.0f, spec;
      if (l == kLabelInstrument) {
        alb = ia;
        spec = (float)I.specular * pow_inst(ndl);
      } else if (l == kLabelSleeve) {
        alb = sl;
        const float u = f.s * inv_pitch, v = f.ang * braid_around;
        const int iu = ((int)std::floor(u * bs)) & (bs - 1),
                  iv = ((int)std::floor(v * bs)) & (bs - 1);
        gain = braid(iu, iv);
        spec = (float)A.sleeve_specular * pow_sleeve(ndl) * gain;
      } else {
        alb = rg;
        spec = (float)A.ring_specular * pow_ring(ndl);
      }
      const float dif = ndl * E * gain;
      const float sp = spec * spec_gain * E;
      cv::Vec3b &o = crow[x];
      for (int c = 0; c < 3; ++c)
        o[c] = sat8(alb[c] * dif + sp);
      if (want_diffuse) {
        cv::Vec3b &od = drow[x];
        for (int c = 0; c < 3; ++c)
          od[c] = sat8(alb[c] * dif);
      }
    }
  }
}

void SceneRenderer::Impl::renderBackground(double exposure, bool want_diffuse) {
  const TissueSpec &T = scene.tissue;
  const LightSpec &L = scene.light;
  const RigidTransform camInBase = state.base_to_camera;
  const cv::Vec3d O = camInBase.t - tQ;
  const cv::Vec3d o(O.dot(te1), O.dot(te2), O.dot(tm));
  const double invR = 1.0 / T.curvature_radius;
  const double N = tissue.size;
  const double E0 = L.intensity * exposure * 256.0;
  const double ref2 = L.reference_distance * L.reference_distance;
  // Exact ray casting at the grid nodes.
  for (int j = 0; j < gh; ++j)
    for (int i = 0; i < gw; ++i) {
      const double u = i * kGrid, v = j * kGrid;
      const cv::Vec3d m = rayDir(u, v);
      const cv::Vec3d dw = camInBase.R * m;
      const cv::Vec3d d(dw.dot(te1), dw.dot(te2), dw.dot(tm));
      // Paraboloid z = (x^2 + y^2) / 2R, then Newton steps with the folds.
      const double a = 0.5 * invR * (d[0] * d[0] + d[1] * d[1]);
      const double b = invR * (o[0] * d[0] + o[1] * d[1]) - d[2];
      const double c = 0.5 * invR * (o[0] * o[0] + o[1] * o[1]) - o[2];
      double lam = -1;
      const double disc = b * b - 4 * a * c;
      if (a > 1e-15 && disc >= 0) {
        const double sq = std::sqrt(disc);
        const double l1 = (-b - sq) / (2 * a), l2 = (-b + sq) / (2 * a);
        lam = l1 > 0 ? l1 : l2;
      } else if (std::abs(b) > 1e-15) {
        lam = -c / b;
      }
      cv::Vec4f &g = grid[(size_t)j * gw + i];
      if (!(lam > 0)) {
        g = cv::Vec4f((float)(N / 2), (float)(N / 2), 0, 0);
        continue;
      }
      double hx = 0, hy = 0, x = 0, y = 0;
      for (int it = 0; it < 2; ++it) {
        x = o[0] + lam * d[0];
        y = o[1] + lam * d[1];
        double h = 0.5 * invR * (x * x + y * y);
        hx = x * invR;
        hy = y * invR;
        for (const Fold &f : folds) {
          const double ph = f.kx * x + f.ky * y + f.phase;
          h += T.fold_amplitude / 3.0 * std::sin(ph);
          hx += T.fold_amplitude / 3.0 * f.kx * std::cos(ph);
          hy += T.fold_amplitude / 3.0 * f.ky * std::cos(ph);
        }
        const double F = o[2] + lam * d[2] - h;
        const double dF = d[2] - hx * d[0] - hy * d[1];
        if (std::abs(dF) < 1e-12)
          break;
        lam -= F / dF;
      }
      const double dn = cv::norm(d);
      const double dist = lam * dn;
      const cv::Vec3d nrm = cv::normalize(cv::Vec3d(-hx, -hy, 1.0));
      const double cosv = std::max(0.0, -nrm.dot(d) / dn);
      const double r2 = (m[0] * m[0] + m[1] * m[1]);
      const double vig = (1 - L.vignetting) + L.vignetting / ((1 + r2) * (1 + r2));
      const double E = E0 * ref2 / (dist * dist) * vig;
      const double tu = std::clamp(x / T.texel_mm + 0.5 * N, 0.0, N - 1.002);
      const double tv = std::clamp(y / T.texel_mm + 0.5 * N, 0.0, N - 1.002);
      g = cv::Vec4f(
          (float)tu, (float)tv, (float)std::min(3e4, E * cosv),
          (float)std::min(3e4, E * T.specular * L.specular * std::pow(cosv, T.shininess)));
    }
  if (want_diffuse)
    backgroundPixels<true>();
  else
    backgroundPixels<false>();
}

template <bool kDiffuse> void SceneRenderer::Impl::backgroundPixels() {
  // Per pixel: bilinear interpolation of the grid (16.16 fixed point), bilinear texture fetch
  // on packed texels, shading.
  std::vector<cv::Vec4f> &rowv = rowbuf;
  rowv.resize(gw);
  const uint32_t *tex = tissue.texels.data();
  const int TN = tissue.size;
  const uint8_t *labels = gb.labels();
  const cv::Rect fg = gb.touched();
  for (int y = 0; y < ch; ++y) {
    const double gy = (y + 0.5) / kGrid;
    const int j = std::min((int)gy, gh - 2);
    const float ty = (float)(gy - j);
    const cv::Vec4f *g0 = &grid[(size_t)j * gw], *g1 = &grid[(size_t)(j + 1) * gw];
    for (int i = 0; i < gw; ++i)
      rowv[i] = g0[i] + (g1[i] - g0[i]) * ty;
    uint8_t *crow = color.ptr<uint8_t>(y);
    uint8_t *drow = diffuse.ptr<uint8_t>(y);
    const uint8_t *lrow = labels + (size_t)y * cw;
    const bool check = y >= fg.y && y < fg.y + fg.height;
    for (int i = 0; i * kGrid < cw; ++i) {
      const cv::Vec4f stepf = (rowv[i + 1] - rowv[i]) * (1.0f / kGrid);
      const cv::Vec4f v0 = rowv[i] + stepf * 0.5f;
      int32_t tu = (int32_t)(v0[0] * 65536.f), tv = (int32_t)(v0[1] * 65536.f);
      int32_t dd = (int32_t)(v0[2] * 256.f), ss = (int32_t)(v0[3] * 256.f);
      const int32_t dtu = (int32_t)(stepf[0] * 65536.f), dtv = (int32_t)(stepf[1] * 65536.f);
      const int32_t ddd = (int32_t)(stepf[2] * 256.f), dss = (int32_t)(stepf[3] * 256.f);
      const int xe = std::min(cw, (i + 1) * kGrid);
      for (int x = i * kGrid; x < xe; ++x, tu += dtu, tv += dtv, dd += ddd, ss += dss) {
        if (check && lrow[x])
          continue;
        const int iu = tu >> 8, iv = tv >> 8;
        const uint32_t fxw = iu & 255, fyw = iv & 255;
        const uint32_t *t0 = tex + (size_t)(iv >> 8) * TN + (iu >> 8);
        const uint32_t c =
            lerpPacked(lerpPacked(t0[0], t0[1], fxw), lerpPacked(t0[TN], t0[TN + 1], fxw), fyw);
        const int D = std::max(0, dd >> 8), S = std::max(0, ss >> 8);
        const int B = c & 255, G = (c >> 8) & 255, Rr = (c >> 16) & 255, gl = c >> 24;
        const int sp = gl * S;
        uint8_t *o = crow + 3 * x;
        o[0] = (uint8_t)std::min(255, (B * D + sp) >> 8);
        o[1] = (uint8_t)std::min(255, (G * D + sp) >> 8);
        o[2] = (uint8_t)std::min(255, (Rr * D + sp) >> 8);
        if (kDiffuse) {
          uint8_t *od = drow + 3 * x;
          od[0] = (uint8_t)std::min(255, (B * D) >> 8);
          od[1] = (uint8_t)std::min(255, (G * D) >> 8);
          od[2] = (uint8_t)std::min(255, (Rr * D) >> 8);
        }
      }
    }
  }
}

// ------------------------------------------------------------------ exact edges

void SceneRenderer::Impl::buildBackboneTable() {
  const PccBackbone &bb = state.actual;
  tab_s.clear();
  tab_c.clear();
  tab_t.clear();
  std::vector<double> knots = {bb.sMin()};
  for (size_t i = 0; i <= bb.segmentCount(); ++i)
    if (bb.connectorS(i) > knots.back())
      knots.push_back(bb.connectorS(i));
  if (bb.sMax() > knots.back())
    knots.push_back(bb.sMax());
  for (size_t k = 0; k + 1 < knots.size(); ++k) {
    const int n = std::max(1, (int)std::ceil((knots[k + 1] - knots[k]) / 0.5));
    for (int i = 0; i < n; ++i)
      tab_s.push_back(knots[k] + (knots[k + 1] - knots[k]) * i / n);
  }
  tab_s.push_back(knots.back());
  for (double sv : tab_s) {
    const BackboneFrame f = bb.frame(sv);
    tab_c.push_back(Tcb.apply(f.p));
    tab_t.push_back(Tcb.R * f.tangent());
  }
}

void SceneRenderer::Impl::backboneAt(double s, cv::Vec3d &c, cv::Vec3d &t) const {
  const size_t n = tab_s.size();
  size_t k = std::upper_bound(tab_s.begin(), tab_s.end(), s) - tab_s.begin();
  k = std::clamp<size_t>(k, 1, n - 1) - 1;
  const double h = tab_s[k + 1] - tab_s[k];
  const double x = std::clamp((s - tab_s[k]) / h, 0.0, 1.0);
  const double x2 = x * x, x3 = x2 * x;
  const double h00 = 2 * x3 - 3 * x2 + 1, h10 = x3 - 2 * x2 + x, h01 = -2 * x3 + 3 * x2,
               h11 = x3 - x2;
  c = h00 * tab_c[k] + (h10 * h) * tab_t[k] + h01 * tab_c[k + 1] + (h11 * h) * tab_t[k + 1];
  t = cv::normalize((1 - x) * tab_t[k] + x * tab_t[k + 1]);
}

double SceneRenderer::Impl::rayTubeDistance(double u, double v, double &s) const {
  const cv::Vec3d m = cv::normalize(rayDir(u, v));
  const PccBackbone &bb = state.actual;
  cv::Vec3d c, t;
  for (int it = 0; it < 6; ++it) {
    backboneAt(s, c, t);
    const double cm = c.dot(m);
    const cv::Vec3d perp = c - cm * m;
    const double g = perp.dot(t);
    const double tm_ = t.dot(m);
    const double gp = std::max(1e-3, 1.0 - tm_ * tm_);
    double step = g / gp;
    step = std::clamp(step, -8.0, 8.0);
    const double ns = std::clamp(s - step, bb.sMin(), bb.sMax());
    if (std::abs(ns - s) < 1e-7) {
      s = ns;
      break;
    }
    s = ns;
  }
  backboneAt(s, c, t);
  return cv::norm(c - c.dot(m) * m);
}

double SceneRenderer::Impl::armSignedDistance(double u, double v, double s0) const {
  double s = s0;
  const double D = rayTubeDistance(u, v, s);
  double su = s, sv = s;
  const double h = 0.25;
  const double Du = rayTubeDistance(u + h, v, su);
  const double Dv = rayTubeDistance(u, v + h, sv);
  const double g = std::hypot((Du - D) / h, (Dv - D) / h);
  return g > 1e-9 ? (radius - D) / g : (radius - D) * 1e9;
}

double SceneRenderer::Impl::rayInstrumentDistance(double u, double v) const {
  const cv::Vec3d m = cv::normalize(rayDir(u, v));
  const cv::Vec3d A = Tcb.apply(state.instrument_tip);
  const cv::Vec3d d = Tcb.R * state.instrument_dir;
  const double L = scene.instrument.length;
  // Closest points between the ray line (through the origin) and the segment A + t d.
  const double b = m.dot(d), dm = m.dot(A), dd = d.dot(A);
  const double den = 1 - b * b;
  double t = den > 1e-12 ? (b * dm - dd) / den : 0.0;
  t = std::clamp(t, 0.0, L);
  const cv::Vec3d P = A + t * d;
  return cv::norm(P - P.dot(m) * m);
}

double SceneRenderer::Impl::instrumentSignedDistance(double u, double v) const {
  const double r = 0.5 * scene.instrument.diameter, h = 0.25;
  const double D = rayInstrumentDistance(u, v);
  const double g = std::hypot((rayInstrumentDistance(u + h, v) - D) / h,
                              (rayInstrumentDistance(u, v + h) - D) / h);
  return g > 1e-9 ? (r - D) / g : (r - D) * 1e9;
}

bool SceneRenderer::Impl::exactHit(double u, double v, double z0, double s0,
                                   double &s_hit) const {
  // First intersection of the pixel ray X = z m with the tube, by Newton on the depth z from
  // the mesh's depth, with the nearest backbone point refined (secant Newton) at each step.
  const cv::Vec3d m = rayDir(u, v);
  const PccBackbone &bb = state.actual;
  double z = z0, s = s0;
  cv::Vec3d c, t;
  auto g = [&](const cv::Vec3d &X, double sv) {
    cv::Vec3d cc, tt;
    backboneAt(sv, cc, tt);
    return (X - cc).dot(tt);
  };
  double dist = 0;
  for (int it = 0; it < 12; ++it) {
    const cv::Vec3d X = z * m;
    for (int k = 0; k < 5; ++k) {
      const double h = 1e-3, g0 = g(X, s), g1 = g(X, s + h);
      const double gp = (g1 - g0) / h;
      if (std::abs(gp) < 1e-6)
        break;
      const double ns = std::clamp(s - std::clamp(g0 / gp, -5.0, 5.0), bb.sMin(), bb.sMax());
      const bool done = std::abs(ns - s) < 1e-10;
      s = ns;
      if (done)
        break;
    }
    backboneAt(s, c, t);
    const cv::Vec3d d = X - c;
    dist = cv::norm(d);
    const double f = dist - radius;
    const double fp = d.dot(m) / std::max(dist, 1e-12);
    if (std::abs(f) < 1e-9)
      break;
    if (fp > -0.05) // nearly grazing: Newton on z is not reliable, bisect below
      break;
    z -= std::clamp(f / fp, -1.0, 1.0);
  }
  if (std::abs(dist - radius) < 1e-9) {
    s_hit = s;
    return true;
  }
  // Robust path: from the ray's closest approach to the backbone (inside the tube if the ray
  // hits it) back towards the camera, the distance to the backbone grows monotonically.
  double sc = s0;
  if (rayTubeDistance(u, v, sc) > radius)
    return false;
  backboneAt(sc, c, t);
  const cv::Vec3d mh = cv::normalize(m);
  const double zc = c.dot(mh) * mh[2];
  double lo = std::max(1e-3, zc - 3 * radius), hi = zc;
  s = sc;
  auto nearestDist = [&](double zz, double &sv) {
    const cv::Vec3d X = zz * m;
    for (int k = 0; k < 8; ++k) {
      const double h = 1e-3, g0 = g(X, sv), g1 = g(X, sv + h);
      const double gp = (g1 - g0) / h;
      if (std::abs(gp) < 1e-6)
        break;
      const double ns = std::clamp(sv - std::clamp(g0 / gp, -5.0, 5.0), bb.sMin(), bb.sMax());
      const bool done = std::abs(ns - sv) < 1e-10;
      sv = ns;
      if (done)
        break;
    }
    cv::Vec3d cc, tt;
    backboneAt(sv, cc, tt);
    return cv::norm(X - cc);
  };
  double slo = s;
  if (nearestDist(lo, slo) < radius)
    return false; // not a clean entry (self-occlusion); let the caller fall back
  for (int it = 0; it < 50; ++it) {
    const double mid = 0.5 * (lo + hi);
    double sm = s;
    if (nearestDist(mid, sm) < radius) {
      hi = mid;
      s = sm;
    } else {
      lo = mid;
    }
  }
  nearestDist(hi, s);
  s_hit = s;
  return true;
}

double SceneRenderer::Impl::bandSignedDistance(int k, double u, double v, double z0,
                                               double s0) const {
  const BandConic &b = bands[k];
  double mag = 1e9;
  for (int e = 0; e < 2; ++e)
    if (b.valid[e])
      mag = std::min(mag, conicDistance(b.C[e], u, v));
  // Inside or outside from the exact surface point's arc length.
  double sh;
  if (exactHit(u, v, z0, s0, sh)) {
    const double sc = state.actual.connectorS(k), hw = 0.5 * scene.arm.ring_width;
    return std::abs(sh - sc) < hw ? mag : -mag;
  }
  // Fallback (grazing rays): the side of each edge plane from the conic sign. The ray passes
  // through the edge disc (q < 0) when the point is on the camera's side of the plane.
  double best = 1e9;
  for (int e = 0; e < 2; ++e) {
    if (!b.valid[e])
      continue;
    const double q = conicValue(b.C[e], u, v);
    const int tau = q < 0 ? b.sigma[e] : -b.sigma[e];
    const int want = e == 0 ? +1 : -1; // inside the band: tip side of edge 0, base side of 1
    const double dist = conicDistance(b.C[e], u, v);
    best = std::min(best, tau == want ? dist : -dist);
  }
  return best;
}

double SceneRenderer::Impl::signedDistance(int idx, uint8_t lp, int qidx, uint8_t lq) const {
  const double u = idx % cw + 0.5, v = idx / cw + 0.5;
  const Fragment *fr = gb.fragments();
  const bool ap = isArmLabel(lp), aq = isArmLabel(lq);
  const bool ip = lp == kLabelInstrument, iq = lq == kLabelInstrument;
  if (ap && aq) {
    const int k = lp >= kLabelRingBase ? lp - kLabelRingBase : lq - kLabelRingBase;
    if ((lp >= kLabelRingBase) == (lq >= kLabelRingBase))
      return 1e9; // self-occlusion of the sleeve, or two bands: no analytic edge
    const int src = fr[idx].invz > 0 ? idx : qidx;
    const double d = bandSignedDistance(k, u, v, 1.0 / fr[src].invz, fr[src].s);
    return lp >= kLabelRingBase ? d : -d;
  }
  bool inst_front;
  if ((ap && iq) || (ip && aq))
    inst_front = (ip ? fr[idx].invz : fr[qidx].invz) > (ip ? fr[qidx].invz : fr[idx].invz);
  else
    inst_front = ip || iq;
  if (inst_front) {
    const double d = instrumentSignedDistance(u, v);
    return ip ? d : -d;
  }
  const double s0 = ap ? fr[idx].s : fr[qidx].s;
  const double d = armSignedDistance(u, v, s0);
  return ap ? d : -d;
}

void SceneRenderer::Impl::antiAlias(bool want_diffuse) {
  cv::Rect R = gb.touched();
  if (R.area() == 0)
    return;
  R = cv::Rect(R.x - 1, R.y - 1, R.width + 2, R.height + 2) & cv::Rect(0, 0, cw, ch);
  uint8_t *labels = gb.labels();
  pending.clear();
  for (int y = R.y; y < R.y + R.height; ++y)
    for (int x = R.x; x < R.x + R.width; ++x) {
      const int idx = y * cw + x;
      const uint8_t lp = labels[idx];
      double best = 1e9;
      int bq = -1;
      const int nb[4][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}};
      for (const auto &o : nb) {
        const int qx = x + o[0], qy = y + o[1];
        if (qx < 0 || qy < 0 || qx >= cw || qy >= ch)
          continue;
        const int q = qy * cw + qx;
        if (labels[q] == lp)
          continue;
        const double d = signedDistance(idx, lp, q, labels[q]);
        if (d < best) {
          best = d;
          bq = q;
        }
      }
      if (bq < 0 || best >= 0.5)
        continue;
      const float a = (float)std::clamp(0.5 + best, 0.0, 1.0);
      Pending p;
      p.idx = idx;
      const cv::Vec3b cp = color(y, x), cq = color(bq / cw, bq % cw);
      for (int c = 0; c < 3; ++c)
        p.col[c] = sat8(a * cp[c] + (1 - a) * cq[c]);
      if (want_diffuse) {
        const cv::Vec3b dp = diffuse(y, x), dq = diffuse(bq / cw, bq % cw);
        for (int c = 0; c < 3; ++c)
          p.dif[c] = sat8(a * dp[c] + (1 - a) * dq[c]);
      }
      p.label = best < 0 ? labels[bq] : lp;
      pending.push_back(p);
    }
  for (const Pending &p : pending) {
    color(p.idx / cw, p.idx % cw) = p.col;
    if (want_diffuse)
      diffuse(p.idx / cw, p.idx % cw) = p.dif;
    labels[p.idx] = p.label;
  }
}

// ------------------------------------------------------------------ frame

void SceneRenderer::Impl::renderGeometry(double t, double exposure, bool want_diffuse) {
  state = evaluateScene(scene, t);
  Tcb = state.base_to_camera.inverse();
  radius = 0.5 * scene.arm.diameter;
  // Band edge conics on the canvas, with the camera's side of each edge plane.
  const PccBackbone &bb = state.actual;
  bands.assign(bb.segmentCount() + 1, BandConic());
  CameraModel canvas;
  canvas.fx = fx;
  canvas.fy = fy;
  canvas.cx = ox - 0.5;
  canvas.cy = oy - 0.5;
  for (size_t k = 0; k <= bb.segmentCount(); ++k)
    for (int e = 0; e < 2; ++e) {
      const double se = bb.connectorS(k) + (e == 0 ? -0.5 : 0.5) * scene.arm.ring_width;
      const BackboneFrame f = bb.frame(se);
      const cv::Vec3d c = Tcb.apply(f.p), n = Tcb.R * f.tangent();
      const cv::Matx33d Cn = circleConicNormalised(c, n, radius);
      const cv::Matx33d A(1.0 / fx, 0, -ox / fx, 0, 1.0 / fy, -oy / fy, 0, 0, 1);
      cv::Matx33d C = A.t() * Cn * A;
      double mx = 0;
      for (int i = 0; i < 9; ++i)
        mx = std::max(mx, std::abs(C.val[i]));
      bands[k].C[e] = mx > 0 ? C * (1.0 / mx) : C;
      bands[k].sigma[e] = (-c).dot(n) > 0 ? 1 : -1;
      bands[k].valid[e] = mx > 0;
    }
  buildBackboneTable();
  gb.clear();
  buildArm();
  if (state.instrument)
    buildInstrument();
  shadeForeground(exposure, want_diffuse);
  renderBackground(exposure, want_diffuse);
  antiAlias(want_diffuse);
}

void SceneRenderer::Impl::addNoise(cv::Mat &bgr, uint64_t index) const {
  if (scene.sensor.noise_sigma <= 0)
    return;
  const size_t rowlen = (size_t)bgr.cols * 3;
  if (rowlen >= kNoiseTable)
    return;
  for (int y = 0; y < bgr.rows; ++y) {
    const uint64_t h =
        mix64(mix64(scene.seed ^ 0x5EEDull) + index * 0x100000001B3ull + (uint64_t)y);
    const size_t off = h % (kNoiseTable - rowlen);
    const uint8_t *np = noise_pos.data() + off, *nn = noise_neg.data() + off;
    uint8_t *p = bgr.ptr<uint8_t>(y);
    size_t i = 0;
#if CV_SIMD
    // Saturating add of the positive part and subtract of the negative part; clipped pixels
    // stay at the white level (the sensor clipped before the read noise is irrelevant there).
    const cv::v_uint8 white = cv::vx_setall_u8(255);
    for (; i + cv::v_uint8::nlanes <= rowlen; i += cv::v_uint8::nlanes) {
      const cv::v_uint8 a = cv::vx_load(p + i);
      const cv::v_uint8 r = (a + cv::vx_load(np + i)) - cv::vx_load(nn + i);
      cv::v_store(p + i, cv::v_select(a == white, a, r));
    }
#endif
    for (; i < rowlen; ++i) {
      const int v = p[i];
      p[i] = (uint8_t)(v == 255 ? 255 : std::clamp(v + np[i] - nn[i], 0, 255));
    }
  }
}

FrameTruth SceneRenderer::Impl::computeTruth(uint64_t index, double t, double exposure,
                                             bool is_long, bool vis) const {
  FrameTruth tr;
  tr.frame_number = index;
  tr.time_s = t;
  tr.camera = cam;
  tr.width = W;
  tr.height = H;
  tr.arm_diameter = scene.arm.diameter;
  tr.exposure = exposure;
  tr.exposure_long = is_long;
  tr.perturbation_mm = state.perturbation_mm;
  tr.camera_to_base = state.base_to_camera;
  tr.tracker_to_base_locator = state.tracker_to_base_locator;
  tr.tracker_to_endoscope_locator = state.tracker_to_endoscope_locator;
  const PccBackbone &bb = state.actual;
  const double r = 0.5 * scene.arm.diameter;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto proj = [&](const cv::Vec3d &p) {
    return p[2] > 1e-9 ? cam.project(cv::Point3d(p[0], p[1], p[2])) : cv::Point2d(nan, nan);
  };
  auto inImage = [&](const cv::Point2d &p) { return p.x >= 0 && p.y >= 0 && p.x < W && p.y < H; };
  const int nb = std::max(2, (int)std::ceil(bb.totalLength()) + 1);
  for (int i = 0; i < nb; ++i) {
    const double s = bb.totalLength() * i / (nb - 1);
    const cv::Vec3d p = Tcb.apply(bb.point(s));
    tr.backbone.push_back(p);
    tr.backbone_px.push_back(proj(p));
  }
  const uint8_t *labels = gb.labels();
  const Fragment *fr = gb.fragments();
  for (size_t k = 0; k <= bb.segmentCount(); ++k) {
    TruthRing ring;
    ring.index = (int)k;
    ring.s = bb.connectorS(k);
    const BackboneFrame f = bb.frame(ring.s);
    ring.center = Tcb.apply(f.p);
    ring.normal = Tcb.R * f.tangent();
    ring.projected_center = proj(ring.center);
    for (int e = 0; e < 2; ++e) {
      const BackboneFrame fe = bb.frame(ring.s + (e == 0 ? -0.5 : 0.5) * scene.arm.ring_width);
      const cv::Vec3d c = Tcb.apply(fe.p), n = Tcb.R * fe.tangent();
      ring.edges[e] = projectCircle(c, n, r, cam);
      const cv::Vec3d n1 = Tcb.R * fe.n1(), n2 = Tcb.R * fe.n2();
      for (int j = 0; j < 72 && !ring.in_view; ++j) {
        const double th = 2 * CV_PI * j / 72;
        const cv::Vec3d p = c + r * (std::cos(th) * n1 + std::sin(th) * n2);
        if (p[2] > 1e-6 && inImage(proj(p)))
          ring.in_view = true;
      }
    }
    if (vis) {
      const cv::Vec3d n1 = Tcb.R * f.n1(), n2 = Tcb.R * f.n2();
      int visible = 0;
      const int M = 180;
      for (int j = 0; j < M; ++j) {
        const double th = 2 * CV_PI * (j + 0.5) / M;
        const cv::Vec3d radial = std::cos(th) * n1 + std::sin(th) * n2;
        const cv::Vec3d p = ring.center + r * radial;
        if (p[2] <= 1e-6 || radial.dot(p) >= 0)
          continue;
        if (!inImage(proj(p)))
          continue;
        const double u = fx * p[0] / p[2] + ox, v = fy * p[1] / p[2] + oy;
        const int px = (int)std::floor(u), py = (int)std::floor(v);
        if (px < 0 || py < 0 || px >= cw || py >= ch)
          continue;
        const size_t idx = (size_t)py * cw + px;
        if (labels[idx] != kLabelRingBase + k)
          continue;
        if (fr[idx].invz > 0 && std::abs(1.0 / fr[idx].invz - p[2]) > 0.05 * r + 0.5)
          continue;
        ++visible;
      }
      ring.visible_fraction = (double)visible / M;
    }
    tr.rings.push_back(ring);
  }
  for (size_t k = 0; k <= bb.segmentCount(); ++k) {
    TruthConnector c;
    c.index = (int)k;
    const BackboneFrame fa = state.actual.frame(state.actual.connectorS(k));
    const BackboneFrame fc = state.commanded.frame(state.commanded.connectorS(k));
    c.actual = fa.p;
    c.actual_normal = fa.tangent();
    c.commanded = fc.p;
    c.commanded_normal = fc.tangent();
    c.actual_pose = {fa.R, fa.p};
    c.commanded_pose = {fc.R, fc.p};
    tr.connectors.push_back(c);
  }
  return tr;
}

void SceneRenderer::render(uint64_t index, double time_s, RenderedFrame &out,
                           const RenderOptions &opt) {
  Impl &m = *impl_;
  if (!m.ok)
    throw std::runtime_error("SceneRenderer::render() before configure()");
  bool is_long = false;
  const double exposure = frameExposure(index, &is_long);
  const int K = std::max(1, m.scene.sensor.motion_blur);
  if (K == 1) {
    m.renderGeometry(time_s, exposure, opt.diffuse);
  } else {
    // Average K sub-frames over the shutter; the truth (and the mask) are those of the
    // frame's centre time, rendered last so the G-buffer holds it.
    m.accum.create(m.ch, m.cw);
    m.accum.setTo(cv::Scalar::all(0));
    if (opt.diffuse) {
      m.accum_diffuse.create(m.ch, m.cw);
      m.accum_diffuse.setTo(cv::Scalar::all(0));
    }
    const double span = m.scene.sensor.shutter * opt.frame_duration_s;
    for (int k = 0; k < K; ++k) {
      const double dt = ((k + 0.5) / K - 0.5) * span;
      m.renderGeometry(time_s + dt, exposure, opt.diffuse);
      cv::add(m.accum, m.color, m.accum, cv::noArray(), CV_16UC3);
      if (opt.diffuse)
        cv::add(m.accum_diffuse, m.diffuse, m.accum_diffuse, cv::noArray(), CV_16UC3);
    }
    m.accum.convertTo(m.color, CV_8UC3, 1.0 / K);
    if (opt.diffuse)
      m.accum_diffuse.convertTo(m.diffuse, CV_8UC3, 1.0 / K);
    cv::Mat3b keep = m.color.clone(), keepd = opt.diffuse ? m.diffuse.clone() : cv::Mat3b();
    m.renderGeometry(time_s, exposure, false);
    keep.copyTo(m.color);
    if (opt.diffuse)
      keepd.copyTo(m.diffuse);
  }
  const cv::Mat labels(m.ch, m.cw, CV_8UC1, m.gb.labels());
  out.bgr.create(m.H, m.W, CV_8UC3);
  if (m.distorted) {
    cv::remap(m.color, out.bgr, m.map1, m.map2, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    if (opt.diffuse) {
      out.diffuse.create(m.H, m.W, CV_8UC3);
      cv::remap(m.diffuse, out.diffuse, m.map1, m.map2, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    }
  } else {
    m.color.copyTo(out.bgr);
    if (opt.diffuse)
      m.diffuse.copyTo(out.diffuse);
  }
  cv::Mat lab;
  if (m.distorted)
    cv::remap(labels, lab, m.map1, cv::Mat(), cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  else
    lab = labels;
  if (opt.labels)
    lab.copyTo(out.labels);
  out.mask.create(m.H, m.W, CV_8UC1);
  uint64_t count = 0;
  for (int y = 0; y < m.H; ++y) {
    const uint8_t *l = lab.ptr<uint8_t>(y);
    uint8_t *o = out.mask.ptr<uint8_t>(y);
    for (int x = 0; x < m.W; ++x) {
      const bool a = isArmLabel(l[x]);
      o[x] = a ? 255 : 0;
      count += a;
    }
  }
  if (opt.noise)
    m.addNoise(out.bgr, index);
  out.truth = m.computeTruth(index, time_s, exposure, is_long, true);
  out.truth.arm_pixel_count = count;
  out.truth.arm_in_view = count > 0;
  if (!opt.mask)
    out.mask.release();
}

FrameTruth SceneRenderer::truthOnly(uint64_t index, double time_s) const {
  Impl &m = *impl_;
  if (!m.ok)
    throw std::runtime_error("SceneRenderer::truthOnly() before configure()");
  bool is_long = false;
  const double exposure = frameExposure(index, &is_long);
  m.state = evaluateScene(m.scene, time_s);
  m.Tcb = m.state.base_to_camera.inverse();
  FrameTruth t = m.computeTruth(index, time_s, exposure, is_long, false);
  return t;
}

} // namespace sf::synth
