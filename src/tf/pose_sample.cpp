#include "tf/pose_sample.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace sf {
namespace tf {

bool samplePose(const PoseSample &s, Pose *out, std::string *why) {
  if (s.has_matrix) {
    /* position, when given, must agree with the matrix translation: take the matrix. */
    return poseFromMatrix(s.matrix, out, why);
  }
  if (!s.has_quaternion) {
    *why = "sample has neither a quaternion nor a matrix";
    return false;
  }
  return poseFromQuaternion(s.position, s.quaternion, out, why);
}

int connectorIndex(const std::string &name) {
  static const std::string prefix = "connector";
  if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0)
    return -1;
  int v = 0;
  for (size_t i = prefix.size(); i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9' || v > 100000)
      return -1;
    v = v * 10 + (name[i] - '0');
  }
  return v;
}

static std::vector<std::string> splitCsv(const std::string &line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r' && c != '\n') {
      cur.push_back(c);
    }
  }
  out.push_back(cur);
  for (std::string &f : out) {
    const size_t b = f.find_first_not_of(" \t"), e = f.find_last_not_of(" \t");
    f = b == std::string::npos ? std::string() : f.substr(b, e - b + 1);
  }
  return out;
}

bool parsePoseCsvHeader(const std::string &line, CsvLayout *l, std::string *why) {
  *l = CsvLayout();
  const std::vector<std::string> cols = splitCsv(line);
  l->columns = int(cols.size());
  for (int i = 0; i < int(cols.size()); ++i) {
    const std::string &c = cols[i];
    int *slot = c == "time"     ? &l->time
                : c == "name"   ? &l->name
                : c == "parent" ? &l->parent
                : c == "x"      ? &l->x
                : c == "y"      ? &l->y
                : c == "z"      ? &l->z
                : c == "qw"     ? &l->qw
                : c == "qx"     ? &l->qx
                : c == "qy"     ? &l->qy
                : c == "qz"     ? &l->qz
                : c == "valid"  ? &l->valid
                : c == "seq"    ? &l->seq
                : c == "nx"     ? &l->nx
                : c == "ny"     ? &l->ny
                : c == "nz"     ? &l->nz
                                : nullptr;
    if (slot)
      *slot = i;
  }
  if (l->time < 0 || l->name < 0 || l->parent < 0 || l->x < 0 || l->y < 0 || l->z < 0 ||
      l->qw < 0 || l->qx < 0 || l->qy < 0 || l->qz < 0) {
    *why = "CSV header must name the columns time,name,parent,x,y,z,qw,qx,qy,qz (got \"" + line +
           "\")";
    return false;
  }
  return true;
}

static bool toDouble(const std::string &s, double *v) {
  if (s.empty())
    return false;
  errno = 0;
  char *end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return errno == 0 && end && *end == '\0';
}

bool parsePoseCsvLine(const std::string &line, const CsvLayout &l, PoseSample *out,
                      std::string *why) {
  const std::vector<std::string> f = splitCsv(line);
  if (int(f.size()) < l.columns) {
    *why = "CSV line has " + std::to_string(f.size()) + " fields, the header " +
           std::to_string(l.columns);
    return false;
  }
  PoseSample s;
  s.name = f[l.name];
  s.parent = f[l.parent];
  if (s.name.empty() || s.parent.empty()) {
    *why = "CSV line has an empty name or parent";
    return false;
  }
  double v[8];
  const int idx[8] = {l.time, l.x, l.y, l.z, l.qw, l.qx, l.qy, l.qz};
  for (int k = 0; k < 8; ++k)
    if (!toDouble(f[idx[k]], &v[k])) {
      *why = "CSV field \"" + f[idx[k]] + "\" is not a number";
      return false;
    }
  s.has_time = true;
  s.time_s = v[0];
  for (int k = 0; k < 3; ++k)
    s.position[k] = v[1 + k];
  for (int k = 0; k < 4; ++k)
    s.quaternion[k] = v[4 + k];
  s.has_quaternion = true;
  if (l.valid >= 0 && !f[l.valid].empty()) {
    const std::string &b = f[l.valid];
    if (b == "1" || b == "true" || b == "True")
      s.valid = true;
    else if (b == "0" || b == "false" || b == "False")
      s.valid = false;
    else {
      *why = "CSV valid field \"" + b + "\" is not 0/1/true/false";
      return false;
    }
  }
  if (l.seq >= 0 && !f[l.seq].empty()) {
    double sq;
    if (toDouble(f[l.seq], &sq)) {
      s.has_seq = true;
      s.seq = int64_t(sq);
    }
  }
  if (l.nx >= 0 && l.ny >= 0 && l.nz >= 0 && !f[l.nx].empty()) {
    double n[3];
    if (toDouble(f[l.nx], &n[0]) && toDouble(f[l.ny], &n[1]) && toDouble(f[l.nz], &n[2])) {
      s.has_normal = true;
      for (int k = 0; k < 3; ++k)
        s.normal[k] = n[k];
    }
  }
  *out = s;
  return true;
}

} // namespace tf
} // namespace sf
