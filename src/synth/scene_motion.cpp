#include "synth/scene_motion.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>

namespace sf::synth {

uint64_t mix64(uint64_t x) {
  // splitmix64 finaliser
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

double seededUnit(uint64_t seed, uint64_t tag) {
  return (double)(mix64(mix64(seed) ^ (tag * 0x632BE59BD9B4E019ull)) >> 11) *
         (1.0 / 9007199254740992.0);
}

RigidTransform lookAt(const cv::Vec3d &position, const cv::Vec3d &target, const cv::Vec3d &up) {
  const cv::Vec3d z = cv::normalize(target - position);
  cv::Vec3d u = up - up.dot(z) * z;
  const cv::Vec3d y = -cv::normalize(u);
  const cv::Vec3d x = y.cross(z);
  RigidTransform T;
  T.R = cv::Matx33d(x(0), y(0), z(0), x(1), y(1), z(1), x(2), y(2), z(2));
  T.t = position;
  return T;
}

namespace {

double osc(const Oscillation &o, double t, uint64_t seed, uint64_t tag) {
  if (o.amplitude == 0)
    return 0;
  const double ph =
      o.phase_deg < -360.0 ? 2 * CV_PI * seededUnit(seed, tag) : o.phase_deg * CV_PI / 180.0;
  return o.amplitude * std::sin(2 * CV_PI * t / o.period_s + ph);
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

cv::Matx33d rodrigues(const cv::Vec3d &w) {
  cv::Matx33d R;
  cv::Rodrigues(w, R);
  return R;
}

std::vector<ArmSegment> perturbed(const std::vector<ArmSegment> &segs, const Perturbation &p,
                                  double delta) {
  std::vector<ArmSegment> out = segs;
  const double psi = p.direction_deg * CV_PI / 180.0;
  for (size_t i = 0; i < out.size(); ++i) {
    if (p.segment >= 0 && (size_t)p.segment != i)
      continue;
    const double phi = out[i].phi_deg * CV_PI / 180.0;
    const double kx = out[i].curvature * std::cos(phi) + delta * std::cos(psi);
    const double ky = out[i].curvature * std::sin(phi) + delta * std::sin(psi);
    out[i].curvature = std::hypot(kx, ky);
    out[i].phi_deg = (out[i].curvature > 0 ? std::atan2(ky, kx) : phi) * 180.0 / CV_PI;
  }
  return out;
}

} // namespace

SceneState evaluateScene(const Scene &scene, double t) {
  SceneState st;
  st.time_s = t;
  const double ta = scene.animate ? t : 0.0;
  const uint64_t seed = scene.seed;
  const ArmSpec &arm = scene.arm;
  const double r = 0.5 * arm.diameter;

  st.commanded_segments = arm.segments;
  for (size_t i = 0; i < arm.segments.size(); ++i) {
    ArmSegment &g = st.commanded_segments[i];
    g.curvature = std::max(0.0, g.curvature + osc(arm.motion[i].curvature, ta, seed, 100 + i));
    g.phi_deg += osc(arm.motion[i].phi, ta, seed, 200 + i);
  }
  st.commanded = PccBackbone(st.commanded_segments, arm.base_extension, arm.tip_extension);
  st.actual_segments = st.commanded_segments;

  // The strongest active perturbation; its extra bending is solved so that the tip moves by
  // exactly the scripted amount (times the ramp).
  double best = 0;
  const Perturbation *active = nullptr;
  for (const Perturbation &p : scene.perturbations) {
    if (t < p.start_s || t > p.end_s)
      continue;
    double w = 1.0;
    if (p.ramp_s > 0)
      w = smoothstep((t - p.start_s) / p.ramp_s) * smoothstep((p.end_s - t) / p.ramp_s);
    if (w * p.amount_mm > best) {
      best = w * p.amount_mm;
      active = &p;
    }
  }
  if (active && best > 0) {
    const cv::Vec3d tip0 = st.commanded.point(st.commanded.totalLength());
    double kmax = 1e9;
    for (const ArmSegment &g : st.commanded_segments)
      kmax = std::min(kmax, 0.9 / r - g.curvature);
    auto dev = [&](double d) {
      PccBackbone b(perturbed(st.commanded_segments, *active, d), 0, 0);
      return cv::norm(b.point(b.totalLength()) - tip0);
    };
    double lo = 0, hi = std::max(0.0, kmax);
    if (dev(hi) <= best) {
      lo = hi;
    } else {
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        (dev(mid) < best ? lo : hi) = mid;
      }
    }
    st.actual_segments = perturbed(st.commanded_segments, *active, 0.5 * (lo + hi));
  }
  st.actual = PccBackbone(st.actual_segments, arm.base_extension, arm.tip_extension);
  st.perturbation_mm = cv::norm(st.actual.point(st.actual.totalLength()) -
                                st.commanded.point(st.commanded.totalLength()));

  // Camera: look-at pose plus a smooth wobble.
  const CameraSpec &c = scene.camera;
  RigidTransform cam = lookAt(c.position, c.target, c.up);
  if (scene.animate) {
    const double P = c.wobble_period_s;
    const cv::Vec3d dt(osc({c.wobble_mm, P, -1000}, t, seed, 300),
                       osc({c.wobble_mm, P * 1.31, -1000}, t, seed, 301),
                       osc({c.wobble_mm, P * 0.77, -1000}, t, seed, 302));
    const double k = CV_PI / 180.0;
    const cv::Vec3d dw(osc({c.wobble_deg * k, P * 1.13, -1000}, t, seed, 303),
                       osc({c.wobble_deg * k, P * 0.89, -1000}, t, seed, 304),
                       osc({c.wobble_deg * k, P * 1.57, -1000}, t, seed, 305));
    cam.t += dt;
    cam.R = cam.R * rodrigues(dw);
  }
  st.base_to_camera = cam;
  const TrackingSpec &k = scene.tracking;
  st.tracker_to_base_locator = k.tracker_to_base_locator;
  st.tracker_to_endoscope_locator = k.tracker_to_base_locator * k.base_locator_to_sf_base * cam *
                                    k.endoscope_locator_to_camera.inverse();

  const InstrumentSpec &in = scene.instrument;
  st.instrument = in.enabled;
  if (in.enabled) {
    st.instrument_dir = cv::normalize(in.direction);
    cv::Vec3d sway(0, 0, 0);
    if (scene.animate && in.sway_mm > 0) {
      sway = cv::Vec3d(osc({in.sway_mm, in.sway_period_s, -1000}, t, seed, 400),
                       osc({in.sway_mm, in.sway_period_s * 1.21, -1000}, t, seed, 401),
                       osc({in.sway_mm, in.sway_period_s * 0.83, -1000}, t, seed, 402));
    }
    st.instrument_tip = in.tip + sway;
  }
  return st;
}

} // namespace sf::synth
