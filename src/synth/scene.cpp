#include "synth/scene.h"

#include <cmath>
#include <fstream>
#include <cctype>
#include <set>
#include <sstream>
#include <stdexcept>

namespace sf::synth {

cv::Matx44d RigidTransform::matrix() const {
  return {R(0, 0), R(0, 1), R(0, 2), t(0), R(1, 0), R(1, 1), R(1, 2), t(1),
          R(2, 0), R(2, 1), R(2, 2), t(2), 0,       0,       0,       1};
}

std::array<double, 4> RigidTransform::quaternion() const {
  // Shepperd's method: numerically stable for any rotation.
  const double tr = R(0, 0) + R(1, 1) + R(2, 2);
  double w, x, y, z;
  if (tr > 0) {
    const double S = std::sqrt(tr + 1.0) * 2;
    w = 0.25 * S;
    x = (R(2, 1) - R(1, 2)) / S;
    y = (R(0, 2) - R(2, 0)) / S;
    z = (R(1, 0) - R(0, 1)) / S;
  } else if (R(0, 0) > R(1, 1) && R(0, 0) > R(2, 2)) {
    const double S = std::sqrt(1.0 + R(0, 0) - R(1, 1) - R(2, 2)) * 2;
    w = (R(2, 1) - R(1, 2)) / S;
    x = 0.25 * S;
    y = (R(0, 1) + R(1, 0)) / S;
    z = (R(0, 2) + R(2, 0)) / S;
  } else if (R(1, 1) > R(2, 2)) {
    const double S = std::sqrt(1.0 + R(1, 1) - R(0, 0) - R(2, 2)) * 2;
    w = (R(0, 2) - R(2, 0)) / S;
    x = (R(0, 1) + R(1, 0)) / S;
    y = 0.25 * S;
    z = (R(1, 2) + R(2, 1)) / S;
  } else {
    const double S = std::sqrt(1.0 + R(2, 2) - R(0, 0) - R(1, 1)) * 2;
    w = (R(1, 0) - R(0, 1)) / S;
    x = (R(0, 2) + R(2, 0)) / S;
    y = (R(1, 2) + R(2, 1)) / S;
    z = 0.25 * S;
  }
  const double n = std::sqrt(w * w + x * x + y * y + z * z) * (w < 0 ? -1 : 1);
  return {w / n, x / n, y / n, z / n};
}

RigidTransform RigidTransform::fromQuaternion(const cv::Vec3d &t, double w, double x, double y,
                                              double z) {
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  w /= n;
  x /= n;
  y /= n;
  z /= n;
  RigidTransform T;
  T.R = cv::Matx33d(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                    2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                    2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y));
  T.t = t;
  return T;
}

namespace {

RigidTransform rotAxis(const cv::Vec3d &axis, double deg, const cv::Vec3d &t) {
  const cv::Vec3d a = axis / cv::norm(axis);
  const double h = 0.5 * deg * CV_PI / 180.0;
  return RigidTransform::fromQuaternion(t, std::cos(h), a(0) * std::sin(h), a(1) * std::sin(h),
                                        a(2) * std::sin(h));
}

} // namespace

TrackingSpec::TrackingSpec() {
  // The rack with the arm sits in the middle of the tracker's volume; the base locator is
  // mounted beside the arm base; the endoscope locator sits on the scope's handle, 320 mm
  // behind the camera. Values are arbitrary but non-trivial (rotations about skew axes).
  tracker_to_base_locator = rotAxis({0.2, 1.0, 0.1}, 160.0, {40.0, -60.0, 1550.0});
  base_locator_to_sf_base = rotAxis({1.0, 0.0, 0.3}, -25.0, {-35.0, 20.0, 45.0});
  endoscope_locator_to_camera = rotAxis({0.1, 0.3, 1.0}, 35.0, {6.0, -12.0, 320.0});
}

Scene::Scene() {
  setSegmentCount(2);
}

void Scene::setSegmentCount(int n) {
  static const ArmSegment defaults[4] = {
      {50.0, 0.008, 10.0}, {50.0, 0.012, 150.0}, {45.0, 0.010, 260.0}, {40.0, 0.012, 40.0}};
  static const double periods[4] = {5.3, 6.7, 4.1, 7.9};
  n = std::max(1, std::min(4, n));
  while ((int)arm.segments.size() < n) {
    const size_t i = arm.segments.size();
    arm.segments.push_back(defaults[i]);
    SegmentMotion m;
    m.curvature = {0.004, periods[i], -1000};
    m.phi = {25.0, periods[i] * 1.37, -1000};
    arm.motion.push_back(m);
  }
  arm.segments.resize(n);
  arm.motion.resize(n);
}

// ---------------------------------------------------------------- JSON reading

namespace {

struct Reader {
  std::string what;

  [[noreturn]] void fail(const std::string &field, const std::string &msg) const {
    throw std::runtime_error(what + ": field '" + field + "' " + msg);
  }

  static std::string join(const std::string &path, const std::string &key) {
    return path.empty() ? key : path + "." + key;
  }

  void keys(const cv::FileNode &n, const std::string &path,
            std::initializer_list<const char *> allowed) const {
    if (!n.isMap())
      fail(path.empty() ? "(top level)" : path, "must be an object");
    std::set<std::string> ok(allowed.begin(), allowed.end());
    for (const std::string &k : n.keys())
      if (!ok.count(k)) {
        std::string list;
        for (const char *a : allowed)
          list += std::string(list.empty() ? "" : ", ") + a;
        fail(join(path, k), "is not a known field (known here: " + list + ")");
      }
  }

  void number(const cv::FileNode &parent, const std::string &path, const char *key, double &out,
              double lo, double hi, const char *unit = "") const {
    const cv::FileNode n = parent[key];
    if (n.empty())
      return;
    const std::string f = join(path, key);
    if (!n.isReal() && !n.isInt())
      fail(f, "must be a number");
    const double v = n.real();
    if (!std::isfinite(v) || v < lo || v > hi) {
      std::ostringstream os;
      os << "must be between " << lo << " and " << hi << (*unit ? " " : "") << unit << " (got " << v
         << ")";
      fail(f, os.str());
    }
    out = v;
  }

  void integer(const cv::FileNode &parent, const std::string &path, const char *key, int &out,
               int lo, int hi) const {
    double v = out;
    number(parent, path, key, v, lo, hi);
    if (!parent[key].empty() && std::floor(v) != v)
      fail(join(path, key), "must be an integer");
    out = (int)v;
  }

  void boolean(const cv::FileNode &parent, const std::string &path, const char *key,
               bool &out) const {
    const cv::FileNode n = parent[key];
    if (n.empty())
      return;
    if (!n.isInt() || ((int)n != 0 && (int)n != 1))
      fail(join(path, key), "must be true or false");
    out = (int)n != 0;
  }

  void string(const cv::FileNode &parent, const std::string &path, const char *key,
              std::string &out) const {
    const cv::FileNode n = parent[key];
    if (n.empty())
      return;
    if (!n.isString())
      fail(join(path, key), "must be a string");
    out = (std::string)n;
  }

  std::vector<double> array(const cv::FileNode &n, const std::string &f, size_t len) const {
    if (!n.isSeq() || n.size() != len)
      fail(f, "must be an array of " + std::to_string(len) + " numbers");
    std::vector<double> v;
    for (size_t i = 0; i < len; ++i) {
      const cv::FileNode e = n[(int)i];
      if (!e.isReal() && !e.isInt())
        fail(f, "must be an array of " + std::to_string(len) + " numbers");
      v.push_back(e.real());
      if (!std::isfinite(v.back()))
        fail(f, "holds a non-finite number");
    }
    return v;
  }

  void vec3(const cv::FileNode &parent, const std::string &path, const char *key, cv::Vec3d &out,
            double lo = -1e5, double hi = 1e5) const {
    const cv::FileNode n = parent[key];
    if (n.empty())
      return;
    const std::string f = join(path, key);
    const std::vector<double> v = array(n, f, 3);
    for (double x : v)
      if (x < lo || x > hi) {
        std::ostringstream os;
        os << "values must be between " << lo << " and " << hi;
        fail(f, os.str());
      }
    out = {v[0], v[1], v[2]};
  }

  void oscillation(const cv::FileNode &parent, const std::string &path, const char *key,
                   Oscillation &o, double max_amp) const {
    const cv::FileNode n = parent[key];
    if (n.empty())
      return;
    const std::string p = join(path, key);
    keys(n, p, {"amplitude", "period", "phase"});
    number(n, p, "amplitude", o.amplitude, 0, max_amp);
    number(n, p, "period", o.period_s, 0.05, 1e6, "s");
    number(n, p, "phase", o.phase_deg, -1e4, 1e4, "degrees");
  }

  void transform(const cv::FileNode &parent, const std::string &path, const char *key,
                 RigidTransform &T) const {
    const cv::FileNode n = parent[key];
    if (n.empty())
      return;
    const std::string p = join(path, key);
    keys(n, p, {"position", "quaternion"});
    cv::Vec3d t = T.t;
    vec3(n, p, "position", t);
    std::array<double, 4> q = T.quaternion();
    if (!n["quaternion"].empty()) {
      const std::vector<double> v = array(n["quaternion"], join(p, "quaternion"), 4);
      const double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
      if (std::abs(norm - 1.0) > 1e-3)
        fail(join(p, "quaternion"), "must be a unit quaternion [w, x, y, z]");
      q = {v[0], v[1], v[2], v[3]};
    }
    T = RigidTransform::fromQuaternion(t, q[0], q[1], q[2], q[3]);
  }
};

// OpenCV's JSON reader is lenient (it accepts ",," and trailing text), so the syntax is checked
// strictly first, with the line and column of the first error.
class JsonSyntax {
public:
  JsonSyntax(const std::string &t, const std::string &what) : t_(t), what_(what) {}
  void check() {
    ws();
    value(0);
    ws();
    if (i_ < t_.size())
      fail("unexpected text after the end of the scene object");
  }

private:
  const std::string &t_;
  const std::string &what_;
  size_t i_ = 0;

  [[noreturn]] void fail(const std::string &msg) const {
    int line = 1, col = 1;
    for (size_t k = 0; k < i_ && k < t_.size(); ++k) {
      if (t_[k] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    throw std::runtime_error(what_ + ": not valid JSON (line " + std::to_string(line) +
                             ", column " + std::to_string(col) + "): " + msg);
  }
  bool digit() const { return i_ < t_.size() && std::isdigit((unsigned char)t_[i_]); }
  void ws() {
    while (i_ < t_.size() && (t_[i_] == ' ' || t_[i_] == '\t' || t_[i_] == '\n' || t_[i_] == '\r'))
      ++i_;
  }
  bool eat(char c) {
    if (i_ < t_.size() && t_[i_] == c) {
      ++i_;
      return true;
    }
    return false;
  }
  void str() {
    if (!eat('"'))
      fail("expected a string");
    while (i_ < t_.size() && t_[i_] != '"') {
      if ((unsigned char)t_[i_] < 0x20)
        fail("control character in a string");
      if (t_[i_] == '\\') {
        ++i_;
        if (i_ >= t_.size() || std::string("\"\\/bfnrtu").find(t_[i_]) == std::string::npos)
          fail("bad escape in a string");
      }
      ++i_;
    }
    if (!eat('"'))
      fail("unterminated string");
  }
  void number() {
    const size_t s = i_;
    eat('-');
    if (!eat('0')) {
      if (!(i_ < t_.size() && t_[i_] >= '1' && t_[i_] <= '9')) {
        i_ = s;
        fail("expected a value");
      }
      while (digit())
        ++i_;
    }
    if (eat('.')) {
      if (!digit())
        fail("bad number");
      while (digit())
        ++i_;
    }
    if (eat('e') || eat('E')) {
      if (!eat('+'))
        eat('-');
      if (!digit())
        fail("bad number");
      while (digit())
        ++i_;
    }
  }
  void value(int depth) {
    if (depth > 64)
      fail("nested too deeply");
    ws();
    if (i_ >= t_.size())
      fail("unexpected end of the file");
    const char c = t_[i_];
    if (c == '{') {
      ++i_;
      ws();
      if (eat('}'))
        return;
      do {
        ws();
        str();
        ws();
        if (!eat(':'))
          fail("expected ':'");
        value(depth + 1);
        ws();
      } while (eat(','));
      if (!eat('}'))
        fail("expected ',' or '}'");
    } else if (c == '[') {
      ++i_;
      ws();
      if (eat(']'))
        return;
      do {
        value(depth + 1);
        ws();
      } while (eat(','));
      if (!eat(']'))
        fail("expected ',' or ']'");
    } else if (c == '"') {
      str();
    } else if (t_.compare(i_, 4, "true") == 0) {
      i_ += 4;
    } else if (t_.compare(i_, 5, "false") == 0) {
      i_ += 5;
    } else if (t_.compare(i_, 4, "null") == 0) {
      fail("null is not a valid value in a scene file (leave the field out for its default)");
    } else {
      number();
    }
  }
};

} // namespace

Scene parseScene(
const std::string &json_text, const std::string &what) {
  Reader rd{what};
  cv::FileStorage fs;
  const size_t first = json_text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos || json_text[first] != '{')
    throw std::runtime_error(what + ": not a JSON scene (expected an object starting with '{')");
  JsonSyntax(json_text, what).check();
  try {
    fs.open(json_text,
            cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_JSON);
  } catch (const cv::Exception &e) {
    std::string msg = e.err;
    const size_t pos = msg.find("): ");
    if (pos != std::string::npos && msg.size() > 60)
      msg = msg.substr(msg.rfind('(', pos));
    throw std::runtime_error(what + ": not valid JSON " + msg);
  }
  if (!fs.isOpened())
    throw std::runtime_error(what + ": not valid JSON");
  const cv::FileNode root = fs.root();
  Scene s;
  rd.keys(root, "",
          {"seed", "animate", "arm", "camera", "tissue", "instrument", "light", "sensor",
           "perturbations", "tracking", "schema"});
  double seed = (double)s.seed;
  rd.number(root, "", "seed", seed, 0, 4294967295.0);
  s.seed = (uint64_t)seed;
  rd.boolean(root, "", "animate", s.animate);

  if (const cv::FileNode a = root["arm"]; !a.empty()) {
    const std::string p = "arm";
    rd.keys(a, p,
            {"segments", "diameter", "ring_width", "base_extension", "tip_extension",
             "sleeve_albedo", "ring_albedo", "sleeve_specular", "sleeve_shininess", "ring_specular",
             "ring_shininess", "braid_pitch", "braid_contrast"});
    rd.number(a, p, "diameter", s.arm.diameter, 1, 60, "mm");
    rd.number(a, p, "ring_width", s.arm.ring_width, 0.2, 30, "mm");
    rd.number(a, p, "base_extension", s.arm.base_extension, 0, 500, "mm");
    rd.number(a, p, "tip_extension", s.arm.tip_extension, 0, 100, "mm");
    rd.vec3(a, p, "sleeve_albedo", s.arm.sleeve_albedo, 0, 1);
    rd.vec3(a, p, "ring_albedo", s.arm.ring_albedo, 0, 1);
    rd.number(a, p, "sleeve_specular", s.arm.sleeve_specular, 0, 10);
    rd.number(a, p, "sleeve_shininess", s.arm.sleeve_shininess, 1, 1000);
    rd.number(a, p, "ring_specular", s.arm.ring_specular, 0, 10);
    rd.number(a, p, "ring_shininess", s.arm.ring_shininess, 1, 1000);
    rd.number(a, p, "braid_pitch", s.arm.braid_pitch, 0.5, 100, "mm");
    rd.number(a, p, "braid_contrast", s.arm.braid_contrast, 0, 1);
    if (const cv::FileNode segs = a["segments"]; !segs.empty()) {
      if (!segs.isSeq() || segs.size() < 1 || segs.size() > 4)
        rd.fail("arm.segments", "must be an array of 1 to 4 segment objects");
      s.setSegmentCount((int)segs.size());
      for (int i = 0; i < (int)segs.size(); ++i) {
        const std::string sp = "arm.segments[" + std::to_string(i) + "]";
        const cv::FileNode g = segs[i];
        rd.keys(g, sp, {"length", "curvature", "phi", "motion"});
        rd.number(g, sp, "length", s.arm.segments[i].length, 1, 1000, "mm");
        rd.number(g, sp, "curvature", s.arm.segments[i].curvature, 0, 1, "1/mm");
        rd.number(g, sp, "phi", s.arm.segments[i].phi_deg, -3600, 3600, "degrees");
        if (const cv::FileNode m = g["motion"]; !m.empty()) {
          rd.keys(m, sp + ".motion", {"curvature", "phi"});
          rd.oscillation(m, sp + ".motion", "curvature", s.arm.motion[i].curvature, 1);
          rd.oscillation(m, sp + ".motion", "phi", s.arm.motion[i].phi, 360);
        }
      }
    }
  }
  if (const cv::FileNode c = root["camera"]; !c.empty()) {
    const std::string p = "camera";
    rd.keys(c, p,
            {"calibration", "hfov", "distortion", "position", "target", "up", "wobble_mm",
             "wobble_deg", "wobble_period"});
    rd.string(c, p, "calibration", s.camera.calibration);
    rd.number(c, p, "hfov", s.camera.hfov_deg, 5, 170, "degrees");
    if (!c["distortion"].empty()) {
      const std::vector<double> d = rd.array(c["distortion"], "camera.distortion", 5);
      for (int i = 0; i < 5; ++i) {
        if (std::abs(d[i]) > 5)
          rd.fail("camera.distortion", "coefficients must be between -5 and 5");
        s.camera.distortion[i] = d[i];
      }
    }
    rd.vec3(c, p, "position", s.camera.position);
    rd.vec3(c, p, "target", s.camera.target);
    rd.vec3(c, p, "up", s.camera.up);
    rd.number(c, p, "wobble_mm", s.camera.wobble_mm, 0, 100, "mm");
    rd.number(c, p, "wobble_deg", s.camera.wobble_deg, 0, 45, "degrees");
    rd.number(c, p, "wobble_period", s.camera.wobble_period_s, 0.05, 1e6, "s");
  }
  if (const cv::FileNode t = root["tissue"]; !t.empty()) {
    const std::string p = "tissue";
    rd.keys(t, p,
            {"distance", "curvature_radius", "fold_amplitude", "fold_wavelength", "albedo",
             "color_variation", "vessel_density", "specular", "shininess", "wetness", "texel_mm",
             "texture_size"});
    rd.number(t, p, "distance", s.tissue.distance, 5, 5000, "mm");
    rd.number(t, p, "curvature_radius", s.tissue.curvature_radius, 20, 1e6, "mm");
    rd.number(t, p, "fold_amplitude", s.tissue.fold_amplitude, 0, 50, "mm");
    rd.number(t, p, "fold_wavelength", s.tissue.fold_wavelength, 2, 1000, "mm");
    rd.vec3(t, p, "albedo", s.tissue.albedo, 0, 1);
    rd.number(t, p, "color_variation", s.tissue.color_variation, 0, 1);
    rd.number(t, p, "vessel_density", s.tissue.vessel_density, 0, 10);
    rd.number(t, p, "specular", s.tissue.specular, 0, 10);
    rd.number(t, p, "shininess", s.tissue.shininess, 1, 1000);
    rd.number(t, p, "wetness", s.tissue.wetness, 0, 1);
    rd.number(t, p, "texel_mm", s.tissue.texel_mm, 0.01, 10, "mm");
    rd.integer(t, p, "texture_size", s.tissue.texture_size, 64, 8192);
  }
  if (const cv::FileNode n = root["instrument"]; !n.empty()) {
    const std::string p = "instrument";
    rd.keys(n, p,
            {"enabled", "tip", "direction", "diameter", "length", "albedo", "specular", "shininess",
             "sway_mm", "sway_period"});
    rd.boolean(n, p, "enabled", s.instrument.enabled);
    rd.vec3(n, p, "tip", s.instrument.tip);
    rd.vec3(n, p, "direction", s.instrument.direction);
    if (cv::norm(s.instrument.direction) < 1e-9)
      rd.fail("instrument.direction", "must not be the zero vector");
    rd.number(n, p, "diameter", s.instrument.diameter, 0.5, 50, "mm");
    rd.number(n, p, "length", s.instrument.length, 1, 2000, "mm");
    rd.vec3(n, p, "albedo", s.instrument.albedo, 0, 1);
    rd.number(n, p, "specular", s.instrument.specular, 0, 10);
    rd.number(n, p, "shininess", s.instrument.shininess, 1, 1000);
    rd.number(n, p, "sway_mm", s.instrument.sway_mm, 0, 100, "mm");
    rd.number(n, p, "sway_period", s.instrument.sway_period_s, 0.05, 1e6, "s");
  }
  if (const cv::FileNode l = root["light"]; !l.empty()) {
    const std::string p = "light";
    rd.keys(l, p, {"intensity", "reference_distance", "specular", "vignetting"});
    rd.number(l, p, "intensity", s.light.intensity, 0, 1000);
    rd.number(l, p, "reference_distance", s.light.reference_distance, 1, 10000, "mm");
    rd.number(l, p, "specular", s.light.specular, 0, 100);
    rd.number(l, p, "vignetting", s.light.vignetting, 0, 1);
  }
  if (const cv::FileNode n = root["sensor"]; !n.empty()) {
    const std::string p = "sensor";
    rd.keys(n, p, {"noise", "exposure", "alternate", "exposure_ratio", "motion_blur", "shutter"});
    rd.number(n, p, "noise", s.sensor.noise_sigma, 0, 100, "DN");
    rd.number(n, p, "exposure", s.sensor.exposure, 0, 1000);
    rd.boolean(n, p, "alternate", s.sensor.alternate);
    rd.number(n, p, "exposure_ratio", s.sensor.exposure_ratio, 1, 1000);
    rd.integer(n, p, "motion_blur", s.sensor.motion_blur, 1, 32);
    rd.number(n, p, "shutter", s.sensor.shutter, 0, 1);
  }
  if (const cv::FileNode ps = root["perturbations"]; !ps.empty()) {
    if (!ps.isSeq())
      rd.fail("perturbations", "must be an array of perturbation objects");
    for (int i = 0; i < (int)ps.size(); ++i) {
      const std::string p = "perturbations[" + std::to_string(i) + "]";
      const cv::FileNode n = ps[i];
      rd.keys(n, p, {"start", "end", "ramp", "amount_mm", "direction", "segment"});
      Perturbation q;
      if (n["start"].empty() || n["end"].empty())
        rd.fail(p + (n["start"].empty() ? ".start" : ".end"), "is required (seconds)");
      rd.number(n, p, "start", q.start_s, 0, 1e7, "s");
      rd.number(n, p, "end", q.end_s, 0, 1e7, "s");
      if (q.end_s < q.start_s)
        rd.fail(p + ".end", "must not be before 'start'");
      rd.number(n, p, "ramp", q.ramp_s, 0, 1e4, "s");
      rd.number(n, p, "amount_mm", q.amount_mm, 0, 200, "mm");
      rd.number(n, p, "direction", q.direction_deg, -3600, 3600, "degrees");
      rd.integer(n, p, "segment", q.segment, -1, 3);
      s.perturbations.push_back(q);
    }
  }
  if (const cv::FileNode t = root["tracking"]; !t.empty()) {
    const std::string p = "tracking";
    rd.keys(t, p,
            {"tracker_to_base_locator", "base_locator_to_sf_base", "endoscope_locator_to_camera",
             "volume_min", "volume_max"});
    rd.transform(t, p, "tracker_to_base_locator", s.tracking.tracker_to_base_locator);
    rd.transform(t, p, "base_locator_to_sf_base", s.tracking.base_locator_to_sf_base);
    rd.transform(t, p, "endoscope_locator_to_camera", s.tracking.endoscope_locator_to_camera);
    rd.vec3(t, p, "volume_min", s.tracking.volume_min);
    rd.vec3(t, p, "volume_max", s.tracking.volume_max);
  }
  validateScene(s, what);
  return s;
}

Scene loadScene(const std::string &path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw std::runtime_error(path + ": cannot open the scene file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseScene(ss.str(), path);
}

void validateScene(const Scene &s, const std::string &what) {
  Reader rd{what};
  const double r = 0.5 * s.arm.diameter;
  if (s.arm.segments.empty() || s.arm.segments.size() > 4)
    rd.fail("arm.segments", "must hold 1 to 4 segments");
  for (size_t i = 0; i < s.arm.segments.size(); ++i) {
    const ArmSegment &g = s.arm.segments[i];
    const SegmentMotion &m = s.arm.motion[i];
    const double kmax = g.curvature + (s.animate ? m.curvature.amplitude : 0.0);
    if (kmax * r >= 0.95) {
      std::ostringstream os;
      os << "gives a bending radius (" << 1.0 / kmax << " mm) that is too tight for an arm of "
         << s.arm.diameter << " mm diameter (the tube would fold: curvature must stay below "
         << 0.95 / r << " 1/mm including its motion amplitude)";
      rd.fail("arm.segments[" + std::to_string(i) + "].curvature", os.str());
    }
    if (g.length < s.arm.ring_width)
      rd.fail("arm.segments[" + std::to_string(i) + "].length",
              "must be longer than the ring width");
  }
  const cv::Vec3d view = s.camera.target - s.camera.position;
  if (cv::norm(view) < 1e-6)
    rd.fail("camera.target", "must differ from camera.position");
  if (cv::norm(view.cross(s.camera.up)) < 1e-6 * cv::norm(view) * cv::norm(s.camera.up))
    rd.fail("camera.up", "must not be parallel to the viewing direction");
}

// ---------------------------------------------------------------- JSON writing

namespace {

std::string num(double v) {
  std::ostringstream os;
  os.precision(12);
  os << v;
  return os.str();
}
std::string vec(const cv::Vec3d &v) {
  return "[" + num(v(0)) + ", " + num(v(1)) + ", " + num(v(2)) + "]";
}
std::string osc(const Oscillation &o) {
  return "{\"amplitude\": " + num(o.amplitude) + ", \"period\": " + num(o.period_s) +
         ", \"phase\": " + num(o.phase_deg) + "}";
}
std::string xf(const RigidTransform &T) {
  const auto q = T.quaternion();
  return "{\"position\": " + vec(T.t) + ", \"quaternion\": [" + num(q[0]) + ", " + num(q[1]) +
         ", " + num(q[2]) + ", " + num(q[3]) + "]}";
}
const char *b(bool v) {
  return v ? "true" : "false";
}

} // namespace

std::string sceneToJson(const Scene &s) {
  std::ostringstream o;
  o << "{\n  \"seed\": " << s.seed << ",\n  \"animate\": " << b(s.animate) << ",\n";
  o << "  \"arm\": {\n    \"segments\": [\n";
  for (size_t i = 0; i < s.arm.segments.size(); ++i) {
    const ArmSegment &g = s.arm.segments[i];
    o << "      {\"length\": " << num(g.length) << ", \"curvature\": " << num(g.curvature)
      << ", \"phi\": " << num(g.phi_deg)
      << ", \"motion\": {\"curvature\": " << osc(s.arm.motion[i].curvature)
      << ", \"phi\": " << osc(s.arm.motion[i].phi) << "}}"
      << (i + 1 < s.arm.segments.size() ? "," : "") << "\n";
  }
  const ArmSpec &a = s.arm;
  o << "    ],\n    \"diameter\": " << num(a.diameter) << ", \"ring_width\": " << num(a.ring_width)
    << ", \"base_extension\": " << num(a.base_extension)
    << ", \"tip_extension\": " << num(a.tip_extension)
    << ",\n    \"sleeve_albedo\": " << vec(a.sleeve_albedo)
    << ", \"ring_albedo\": " << vec(a.ring_albedo)
    << ",\n    \"sleeve_specular\": " << num(a.sleeve_specular)
    << ", \"sleeve_shininess\": " << num(a.sleeve_shininess)
    << ", \"ring_specular\": " << num(a.ring_specular)
    << ", \"ring_shininess\": " << num(a.ring_shininess)
    << ",\n    \"braid_pitch\": " << num(a.braid_pitch)
    << ", \"braid_contrast\": " << num(a.braid_contrast) << "\n  },\n";
  const CameraSpec &c = s.camera;
  o << "  \"camera\": {";
  if (!c.calibration.empty())
    o << "\"calibration\": \"" << c.calibration << "\", ";
  o << "\"hfov\": " << num(c.hfov_deg) << ", \"distortion\": [" << num(c.distortion[0]) << ", "
    << num(c.distortion[1]) << ", " << num(c.distortion[2]) << ", " << num(c.distortion[3]) << ", "
    << num(c.distortion[4]) << "],\n    \"position\": " << vec(c.position)
    << ", \"target\": " << vec(c.target) << ", \"up\": " << vec(c.up)
    << ",\n    \"wobble_mm\": " << num(c.wobble_mm) << ", \"wobble_deg\": " << num(c.wobble_deg)
    << ", \"wobble_period\": " << num(c.wobble_period_s) << "},\n";
  const TissueSpec &t = s.tissue;
  o << "  \"tissue\": {\"distance\": " << num(t.distance)
    << ", \"curvature_radius\": " << num(t.curvature_radius)
    << ", \"fold_amplitude\": " << num(t.fold_amplitude)
    << ", \"fold_wavelength\": " << num(t.fold_wavelength) << ",\n    \"albedo\": " << vec(t.albedo)
    << ", \"color_variation\": " << num(t.color_variation)
    << ", \"vessel_density\": " << num(t.vessel_density) << ", \"specular\": " << num(t.specular)
    << ", \"shininess\": " << num(t.shininess) << ", \"wetness\": " << num(t.wetness)
    << ",\n    \"texel_mm\": " << num(t.texel_mm) << ", \"texture_size\": " << t.texture_size
    << "},\n";
  const InstrumentSpec &n = s.instrument;
  o << "  \"instrument\": {\"enabled\": " << b(n.enabled) << ", \"tip\": " << vec(n.tip)
    << ", \"direction\": " << vec(n.direction) << ", \"diameter\": " << num(n.diameter)
    << ", \"length\": " << num(n.length) << ",\n    \"albedo\": " << vec(n.albedo)
    << ", \"specular\": " << num(n.specular) << ", \"shininess\": " << num(n.shininess)
    << ", \"sway_mm\": " << num(n.sway_mm) << ", \"sway_period\": " << num(n.sway_period_s)
    << "},\n";
  o << "  \"light\": {\"intensity\": " << num(s.light.intensity)
    << ", \"reference_distance\": " << num(s.light.reference_distance)
    << ", \"specular\": " << num(s.light.specular)
    << ", \"vignetting\": " << num(s.light.vignetting) << "},\n";
  o << "  \"sensor\": {\"noise\": " << num(s.sensor.noise_sigma)
    << ", \"exposure\": " << num(s.sensor.exposure) << ", \"alternate\": " << b(s.sensor.alternate)
    << ", \"exposure_ratio\": " << num(s.sensor.exposure_ratio)
    << ", \"motion_blur\": " << s.sensor.motion_blur << ", \"shutter\": " << num(s.sensor.shutter)
    << "},\n";
  o << "  \"perturbations\": [";
  for (size_t i = 0; i < s.perturbations.size(); ++i) {
    const Perturbation &p = s.perturbations[i];
    o << (i ? ",\n    " : "\n    ") << "{\"start\": " << num(p.start_s)
      << ", \"end\": " << num(p.end_s) << ", \"ramp\": " << num(p.ramp_s)
      << ", \"amount_mm\": " << num(p.amount_mm) << ", \"direction\": " << num(p.direction_deg)
      << ", \"segment\": " << p.segment << "}";
  }
  o << (s.perturbations.empty() ? "],\n" : "\n  ],\n");
  const TrackingSpec &k = s.tracking;
  o << "  \"tracking\": {\n    \"tracker_to_base_locator\": " << xf(k.tracker_to_base_locator)
    << ",\n    \"base_locator_to_sf_base\": " << xf(k.base_locator_to_sf_base)
    << ",\n    \"endoscope_locator_to_camera\": " << xf(k.endoscope_locator_to_camera)
    << ",\n    \"volume_min\": " << vec(k.volume_min) << ", \"volume_max\": " << vec(k.volume_max)
    << "\n  }\n}\n";
  return o.str();
}

} // namespace sf::synth
