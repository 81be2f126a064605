// Side streams of the synthetic scene in the shared pose-stream format (docs/pose-streams.md):
// tracker samples (endoscope_locator and base_locator in "tracker"), control-model samples
// (commanded connector<i> poses in "sf_base"), as JSON objects, JSON Lines or CSV, and the
// tree configuration JSON that framexform reads.
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "synth/scene.h"
#include "synth/scene_renderer.h"

namespace sf::synth {

struct PoseSample {
  std::string name, parent;
  double time = 0;     // seconds (running time of the frame)
  RigidTransform pose; // parent -> name
  bool valid = true;
  int64_t seq = -1; // < 0: not written
  bool has_normal = false;
  cv::Vec3d normal{0, 0, 1};
};

// endoscope_locator and base_locator poses in the tracker frame for a frame's truth.
std::vector<PoseSample> trackerSamples(const FrameTruth &truth, double time_s, int64_t seq);
// Commanded connector poses connector0..connectorN in sf_base (with the tangent as normal).
std::vector<PoseSample> controlSamples(const FrameTruth &truth, double time_s, int64_t seq);

std::string poseSampleJson(const PoseSample &s);
// A JSON array of samples (one UDP datagram).
std::string poseSamplesJson(const std::vector<PoseSample> &samples);
const char *poseCsvHeader(); // without newline
std::string poseSampleCsv(const PoseSample &s);

// The tree configuration (static hand-eye and base transforms of the scene, and which source
// drives each moving link). Empty source strings are written as null; a non-empty stamp is
// written as the sources' "stamp" mode (e.g. "sender-unix" for OpenIGTLink).
std::string treeConfigJson(const Scene &scene, const std::string &endoscope_source,
                           const std::string &base_source,
                           const std::string &stamp = std::string());

// Appends samples to a file: CSV when the name ends in ".csv", JSON Lines otherwise.
class PoseFileWriter {
public:
  // Throws std::runtime_error when the file cannot be created.
  void open(const std::string &path);
  bool isOpen() const { return out_.is_open(); }
  void write(const std::vector<PoseSample> &samples); // flushes
  void close();
  bool good() const { return out_.good(); }

private:
  std::ofstream out_;
  bool csv_ = false;
};

} // namespace sf::synth
