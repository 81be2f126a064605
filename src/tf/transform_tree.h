/* The transformation tree: named frames joined by static links (calibrations) and moving links
 * (tracker poses, buffered in time). A lookup of any frame pair at a time evaluates every link
 * of the chain at that one time, as ROS tf2 does, and fails with a typed reason instead of
 * extrapolating. Each frame has at most one parent, so the frames form a forest; links that
 * would give a frame two parents or close a cycle are rejected.
 *
 * Thread-safe: pose sources insert from their own threads while a streaming thread looks up. */
#pragma once

#include "tf/pose_buffer.h"

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

namespace sf {
namespace tf {

struct LinkStats {
  uint64_t accepted = 0;         /* samples stored */
  uint64_t replaced = 0;         /* samples that replaced one with the same stamp */
  uint64_t rejected_invalid = 0; /* NaN, non-unit quaternion, non-rigid matrix */
  uint64_t rejected_old = 0;     /* older than the buffer length on arrival */
  int64_t newest_ns = 0;
  size_t buffered = 0;
  std::string last_rejection;
};

struct LinkInfo {
  std::string parent, child;
  bool is_static = false;
  int64_t latency_ns = 0;
  LinkStats stats;
};

struct TreeLookup {
  LookupStatus status = LookupStatus::NoData;
  Pose pose;           /* target <- source: maps source coordinates to the target frame */
  int64_t age_ns = -1; /* the largest age over the moving links used (-1: none used) */
  std::string link;    /* "parent -> child" of the link that failed, if any */
  std::string message; /* a full sentence for the user when status != Ok */
  bool ok() const { return status == LookupStatus::Ok; }
};

class TransformTree {
public:
  explicit TransformTree(int64_t buffer_length_ns = 10000000000LL);
  TransformTree(const TransformTree &) = delete;
  TransformTree &operator=(const TransformTree &) = delete;

  /* Frames: adding an existing name is a no-op. With a fixed frame list (restrictFrames), links
   * naming other frames are rejected, so typos in a configuration fail loudly. */
  int addFrame(const std::string &name);
  void restrictFrames(bool on) { restrict_frames_ = on; }
  bool hasFrame(const std::string &name) const;

  /* Throw std::invalid_argument (unknown frame, self link, second parent, cycle). */
  void addStatic(const std::string &parent, const std::string &child, const Pose &child_in_parent);
  int addMoving(const std::string &parent, const std::string &child, int64_t latency_ns = 0);

  /* A box (mm, in frame `frame`) that the origin of every moving link child of `frame` must be
   * in: outside it, lookups fail with OutOfVolume. */
  void setMeasurementVolume(const std::string &frame, const Eigen::Vector3d &min,
                            const Eigen::Vector3d &max);

  /* The moving link whose child is `child` (-1 if none). */
  int movingLinkForChild(const std::string &child) const;
  int64_t linkLatency(int link) const;

  /* Inserts a sample, stamped on the pipeline clock (ns) before the link's latency is taken
   * off. Validates the numbers; rejected samples are counted. Returns false when rejected. */
  bool insert(int link, int64_t stamp_ns, const Pose &pose, bool valid = true);
  bool insertQuaternion(int link, int64_t stamp_ns, const double pos[3], const double wxyz[4],
                        bool valid = true);
  bool insertMatrix(int link, int64_t stamp_ns, const double m[16], bool valid = true);
  void countRejected(int link, const std::string &why);

  /* A resolved chain: resolve once, look up per frame. */
  struct Path {
    std::vector<int> up_source; /* links walked from the source up to the common ancestor */
    std::vector<int> up_target; /* links walked from the target up to the common ancestor */
    std::string target, source;
  };
  bool resolve(const std::string &target, const std::string &source, Path *path,
               TreeLookup *failure) const;
  TreeLookup lookup(const Path &path, int64_t t_ns, const LookupParams &p) const;
  TreeLookup lookup(const std::string &target, const std::string &source, int64_t t_ns,
                    const LookupParams &p) const;
  /* Like lookup, but while the result is Future waits up to wait_ns for new samples. */
  TreeLookup lookupWait(const Path &path, int64_t t_ns, const LookupParams &p,
                        int64_t wait_ns) const;

  std::vector<LinkInfo> links() const;
  size_t numFrames() const { return frames_.size(); }

private:
  struct Frame {
    std::string name;
    int parent_link = -1;
  };
  struct Link {
    int parent = -1, child = -1;
    bool is_static = false;
    Pose static_pose;
    PoseBuffer buffer;
    int64_t latency_ns = 0;
    LinkStats stats;
  };
  int frameIndex(const std::string &name) const;
  int linkFor(const std::string &parent, const std::string &child, bool is_static);
  std::string linkName(int link) const;
  TreeLookup lookupLocked(const Path &path, int64_t t_ns, const LookupParams &p) const;
  bool evalLink(int link, int64_t t_ns, const LookupParams &p, Pose *out, int64_t *age,
                TreeLookup *failure) const;

  int64_t buffer_length_ns_;
  bool restrict_frames_ = false;
  std::vector<Frame> frames_;
  std::unordered_map<std::string, int> frame_index_;
  std::vector<Link> links_;
  int volume_frame_ = -1;
  Eigen::Vector3d volume_min_, volume_max_;
  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
};

} // namespace tf
} // namespace sf
