#include "synth/random_scene.h"

#include <algorithm>
#include <cmath>

#include "synth/scene_motion.h"

namespace sf::synth {

namespace {

struct Rand {
  uint64_t seed;
  uint64_t n = 0;
  double u(double a = 0, double b = 1) { return a + (b - a) * seededUnit(seed, 1000 + n++); }
  int i(int a, int b) { return std::min(b, a + (int)std::floor(u() * (b - a + 1))); }
  bool p(double prob) { return u() < prob; }
  cv::Vec3d jitter(const cv::Vec3d &c, double d) {
    return {std::clamp(c[0] + u(-d, d), 0.0, 1.0), std::clamp(c[1] + u(-d, d), 0.0, 1.0),
            std::clamp(c[2] + u(-d, d), 0.0, 1.0)};
  }
};

} // namespace

Scene randomScene(uint64_t seed, const Scene &base) {
  Rand R{seed};
  Scene s = base;
  s.seed = seed;
  s.animate = true;
  const double pick = R.u();
  s.setSegmentCount(pick < 0.15 ? 1 : pick < 0.65 ? 2 : pick < 0.85 ? 3 : 4);
  s.arm.diameter = R.u(10, 18);
  s.arm.ring_width = R.u(2, 5);
  const double r = 0.5 * s.arm.diameter;
  for (size_t i = 0; i < s.arm.segments.size(); ++i) {
    ArmSegment &g = s.arm.segments[i];
    g.length = R.u(35, 60);
    const double kmax = 0.8 / r;
    SegmentMotion &m = s.arm.motion[i];
    m.curvature.amplitude = R.u(0, 0.006);
    m.curvature.period_s = R.u(2, 9);
    m.phi.amplitude = R.u(0, 40);
    m.phi.period_s = R.u(2, 9);
    g.curvature = R.u(0, std::min(0.03, kmax - m.curvature.amplitude));
    g.phi_deg = R.u(0, 360);
  }
  // Silicone / braided sleeves from white to grey, beige and pale blue.
  const cv::Vec3d sleeves[4] = {
      {0.80, 0.79, 0.76}, {0.55, 0.56, 0.58}, {0.78, 0.70, 0.58}, {0.62, 0.70, 0.80}};
  s.arm.sleeve_albedo = R.jitter(sleeves[R.i(0, 3)], 0.06);
  s.arm.ring_albedo = R.jitter({0.10, 0.62, 0.22}, 0.07);
  s.arm.sleeve_specular = R.u(0.05, 0.5);
  s.arm.sleeve_shininess = R.u(5, 30);
  s.arm.ring_specular = R.u(0.1, 0.8);
  s.arm.ring_shininess = R.u(15, 80);
  s.arm.braid_pitch = R.u(2.5, 7);
  s.arm.braid_contrast = R.u(0.05, 0.45);

  // Camera: looking at a point of the arm's initial shape from 80 to 190 mm, from the side
  // of the base (like a laparoscope beside the trocar) at 20 to 80 degrees to the arm.
  PccBackbone bb(s.arm.segments, s.arm.base_extension, s.arm.tip_extension);
  const double st = R.u(0.3, 0.7) * bb.totalLength();
  const BackboneFrame f = bb.frame(st);
  const double el = R.u(20, 80) * CV_PI / 180, az = R.u(0, 2 * CV_PI);
  const cv::Vec3d side = std::cos(az) * f.n1() + std::sin(az) * f.n2();
  const cv::Vec3d dir = cv::normalize(-std::cos(el) * f.tangent() + std::sin(el) * side);
  const double dist = R.u(80, 190);
  s.camera.target = f.p + R.u(-5, 5) * f.n1() + R.u(-5, 5) * f.n2();
  s.camera.position = f.p + dist * dir;
  cv::Vec3d up = cv::normalize(cv::Vec3d(R.u(-1, 1), R.u(-1, 1), R.u(-1, 1)));
  if (cv::norm(up.cross(dir)) < 0.2)
    up = f.n1();
  s.camera.up = up;
  if (s.camera.calibration.empty())
    s.camera.hfov_deg = R.u(55, 90);
  s.camera.wobble_mm = R.u(0, 5);
  s.camera.wobble_deg = R.u(0, 3);
  s.camera.wobble_period_s = R.u(3, 10);

  s.tissue.distance = dist + R.u(40, 160);
  s.tissue.curvature_radius = R.u(120, 600);
  s.tissue.fold_amplitude = R.u(0, 12);
  s.tissue.fold_wavelength = R.u(20, 80);
  const cv::Vec3d tissues[3] = {{0.80, 0.33, 0.30}, {0.85, 0.50, 0.48}, {0.60, 0.18, 0.16}};
  s.tissue.albedo = R.jitter(tissues[R.i(0, 2)], 0.06);
  s.tissue.color_variation = R.u(0.15, 0.55);
  s.tissue.vessel_density = R.u(0.2, 2.5);
  s.tissue.specular = R.u(0.3, 1.8);
  s.tissue.shininess = R.u(10, 60);
  s.tissue.wetness = R.u(0.1, 0.9);

  s.instrument.enabled = R.p(0.4);
  if (s.instrument.enabled) {
    const BackboneFrame g = bb.frame(R.u(0.2, 0.9) * bb.totalLength());
    const cv::Vec3d toward = cv::normalize(s.camera.position - g.p);
    s.instrument.tip = g.p + R.u(0.3, 0.7) * dist * toward + R.u(-20, 20) * g.n1();
    s.instrument.direction =
        cv::normalize(cv::Vec3d(R.u(-1, 1), R.u(-1, 1), R.u(-1, 1)) + 0.5 * toward);
    s.instrument.diameter = R.u(3, 10);
    s.instrument.albedo = R.jitter({0.45, 0.46, 0.48}, 0.1);
  }
  s.light.intensity = R.u(0.6, 1.6);
  s.light.reference_distance = dist;
  s.light.specular = R.u(0.5, 1.5);
  s.light.vignetting = R.u(0, 0.6);
  s.sensor.noise_sigma = R.u(0.3, 4);
  s.sensor.exposure = R.u(0.6, 1.5);
  validateScene(s, "random scene");
  return s;
}

} // namespace sf::synth
