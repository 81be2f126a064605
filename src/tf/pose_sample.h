/* One pose sample of the pose-stream contract (docs/pose-streams.md) and its CSV form.
 * The JSON form (UDP datagrams, JSON Lines files) is parsed in gst/common/sf-pose-source.cpp
 * with json-glib; both produce this struct. */
#pragma once

#include "tf/rigid_pose.h"

#include <cstdint>
#include <string>
#include <vector>

namespace sf {
namespace tf {

struct PoseSample {
  std::string name;   /* the child frame, or connector<i> */
  std::string parent; /* the frame the pose is expressed in */
  bool has_time = false;
  double time_s = 0.0; /* sender time stamp (s) */
  double position[3] = {0, 0, 0};
  bool has_quaternion = false;
  double quaternion[4] = {1, 0, 0, 0}; /* w x y z */
  bool has_matrix = false;
  double matrix[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; /* row-major */
  bool valid = true;
  bool has_seq = false;
  int64_t seq = 0;
  bool has_normal = false;
  double normal[3] = {0, 0, 1};
};

/* The validated rigid pose of a sample (quaternion or matrix). */
bool samplePose(const PoseSample &s, Pose *out, std::string *why);

/* Index of connector<i> names (-1 when the name is not of that form). */
int connectorIndex(const std::string &name);

/* CSV: a header line names the columns (time,name,parent,x,y,z,qw,qx,qy,qz[,valid], plus the
 * optional extension columns seq,nx,ny,nz), then one sample per line. */
struct CsvLayout {
  int time = -1, name = -1, parent = -1, x = -1, y = -1, z = -1;
  int qw = -1, qx = -1, qy = -1, qz = -1, valid = -1, seq = -1, nx = -1, ny = -1, nz = -1;
  int columns = 0;
};
bool parsePoseCsvHeader(const std::string &line, CsvLayout *layout, std::string *why);
bool parsePoseCsvLine(const std::string &line, const CsvLayout &layout, PoseSample *out,
                      std::string *why);

} // namespace tf
} // namespace sf
