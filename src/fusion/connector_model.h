/* The control model's commanded connector frames, buffered in time per connector index and
 * interpolated at a frame's capture time with the same rules as the tracker links
 * (tf/pose_buffer.h: linear + SLERP, no extrapolation, gap and age limits, typed failures).
 * Thread-safe: a pose source inserts from its thread, the sink looks up. */
#pragma once

#include "tf/pose_buffer.h"

#include <map>
#include <mutex>
#include <string>

namespace sf {
namespace fusion {

struct CommandedConnector {
  tf::LookupStatus status = tf::LookupStatus::NoData;
  Eigen::Vector3d position = Eigen::Vector3d::Zero(); /* mm, in the model's frame */
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  /* unit backbone tangent */
  int64_t age_ns = -1;
};

class ConnectorModel {
public:
  explicit ConnectorModel(int64_t buffer_length_ns = 10000000000LL)
      : length_ns_(buffer_length_ns) {}

  /* The connector frame: its z axis is the backbone tangent. An explicit normal (the contract's
   * optional "normal") overrides the quaternion's z axis. Returns false (and counts) for
   * non-finite numbers, non-unit quaternions or a zero normal. */
  bool insert(int index, int64_t stamp_ns, const tf::Pose &pose, const Eigen::Vector3d *normal,
              bool valid);
  void clear() {
    std::lock_guard<std::mutex> lk(mu_);
    buffers_.clear();
    rejected_ = accepted_ = 0;
  }
  void countRejected() {
    std::lock_guard<std::mutex> lk(mu_);
    rejected_++;
  }
  CommandedConnector lookup(int index, int64_t t_ns, const tf::LookupParams &p) const;
  bool known(int index) const;
  size_t size() const;
  uint64_t rejected() const {
    std::lock_guard<std::mutex> lk(mu_);
    return rejected_;
  }
  uint64_t accepted() const {
    std::lock_guard<std::mutex> lk(mu_);
    return accepted_;
  }

private:
  int64_t length_ns_;
  mutable std::mutex mu_;
  std::map<int, tf::PoseBuffer> buffers_;
  uint64_t rejected_ = 0, accepted_ = 0;
};

} // namespace fusion
} // namespace sf
