#include "synth/pose_streams.h"

#include <cstdio>
#include <stdexcept>

namespace sf::synth {

std::vector<PoseSample> trackerSamples(const FrameTruth &t, double time_s, int64_t seq) {
  std::vector<PoseSample> v(2);
  v[0].name = "endoscope_locator";
  v[0].parent = "tracker";
  v[0].pose = t.tracker_to_endoscope_locator;
  v[1].name = "base_locator";
  v[1].parent = "tracker";
  v[1].pose = t.tracker_to_base_locator;
  for (PoseSample &s : v) {
    s.time = time_s;
    s.seq = seq;
  }
  return v;
}

std::vector<PoseSample> controlSamples(const FrameTruth &t, double time_s, int64_t seq) {
  std::vector<PoseSample> v;
  for (const TruthConnector &c : t.connectors) {
    PoseSample s;
    s.name = "connector" + std::to_string(c.index);
    s.parent = "sf_base";
    s.time = time_s;
    s.pose = c.commanded_pose;
    s.seq = seq;
    s.has_normal = true;
    s.normal = c.commanded_normal;
    v.push_back(s);
  }
  return v;
}

namespace {

std::string fmt(const char *f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}
std::string vec3(const cv::Vec3d &v) {
  return "[" + fmt("%.6f", v[0]) + ", " + fmt("%.6f", v[1]) + ", " + fmt("%.6f", v[2]) + "]";
}
std::string quat(const RigidTransform &T) {
  const auto q = T.quaternion();
  return "[" + fmt("%.12f", q[0]) + ", " + fmt("%.12f", q[1]) + ", " + fmt("%.12f", q[2]) + ", " +
         fmt("%.12f", q[3]) + "]";
}

} // namespace

std::string poseSampleJson(const PoseSample &s) {
  std::string o = "{\"name\": \"" + s.name + "\", \"parent\": \"" + s.parent +
                  "\", \"time\": " + fmt("%.9f", s.time) + ", \"position\": " + vec3(s.pose.t) +
                  ", \"quaternion\": " + quat(s.pose);
  if (!s.valid)
    o += ", \"valid\": false";
  if (s.seq >= 0)
    o += ", \"seq\": " + std::to_string(s.seq);
  if (s.has_normal)
    o += ", \"normal\": [" + fmt("%.9f", s.normal[0]) + ", " + fmt("%.9f", s.normal[1]) + ", " +
         fmt("%.9f", s.normal[2]) + "]";
  return o + "}";
}

std::string poseSamplesJson(const std::vector<PoseSample> &samples) {
  std::string o = "[";
  for (size_t i = 0; i < samples.size(); ++i)
    o += (i ? ", " : "") + poseSampleJson(samples[i]);
  return o + "]";
}

const char *poseCsvHeader() {
  return "time,name,parent,x,y,z,qw,qx,qy,qz,valid";
}

std::string poseSampleCsv(const PoseSample &s) {
  const auto q = s.pose.quaternion();
  return fmt("%.9f", s.time) + "," + s.name + "," + s.parent + "," + fmt("%.6f", s.pose.t[0]) +
         "," + fmt("%.6f", s.pose.t[1]) + "," + fmt("%.6f", s.pose.t[2]) + "," +
         fmt("%.12f", q[0]) + "," + fmt("%.12f", q[1]) + "," + fmt("%.12f", q[2]) + "," +
         fmt("%.12f", q[3]) + "," + (s.valid ? "true" : "false");
}

std::string treeConfigJson(const Scene &scene, const std::string &endo, const std::string &base,
                           const std::string &stamp) {
  const TrackingSpec &k = scene.tracking;
  auto src = [&](const std::string &s) {
    if (s.empty())
      return std::string("null");
    return "\"" + s + "\"" + (stamp.empty() ? std::string() : ", \"stamp\": \"" + stamp + "\"");
  };
  auto st = [&](const char *parent, const char *child, const RigidTransform &T) {
    return std::string("    {\"parent\": \"") + parent + "\", \"child\": \"" + child +
           "\", \"position\": " + vec3(T.t) + ", \"quaternion\": " + quat(T) + "}";
  };
  std::string o = "{\n  \"frames\": [\"tracker\", \"endoscope_locator\", \"camera\", "
                  "\"base_locator\", \"sf_base\"],\n  \"static\": [\n";
  o += st("endoscope_locator", "camera", k.endoscope_locator_to_camera) + ",\n";
  o += st("base_locator", "sf_base", k.base_locator_to_sf_base) + "\n  ],\n";
  o += "  \"moving\": [\n    {\"parent\": \"tracker\", \"child\": \"endoscope_locator\", "
       "\"source\": " +
       src(endo) + ", \"latency_ms\": 0},\n";
  o += "    {\"parent\": \"tracker\", \"child\": \"base_locator\", \"source\": " + src(base) +
       ", \"latency_ms\": 0}\n  ],\n";
  o += "  \"measurement_volume\": {\"type\": \"box\", \"min\": " + vec3(k.volume_min) +
       ", \"max\": " + vec3(k.volume_max) + "}\n}\n";
  return o;
}

void PoseFileWriter::open(const std::string &path) {
  close();
  csv_ = path.size() >= 4 && path.compare(path.size() - 4, 4, ".csv") == 0;
  out_.open(path, std::ios::out | std::ios::trunc);
  if (!out_)
    throw std::runtime_error(path + ": cannot create the pose file");
  if (csv_)
    out_ << poseCsvHeader() << "\n";
}

void PoseFileWriter::write(const std::vector<PoseSample> &samples) {
  for (const PoseSample &s : samples)
    out_ << (csv_ ? poseSampleCsv(s) : poseSampleJson(s)) << "\n";
  out_.flush();
}

void PoseFileWriter::close() {
  if (out_.is_open())
    out_.close();
}

} // namespace sf::synth
