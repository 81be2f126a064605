#include "fusion/connector_model.h"

namespace sf {
namespace fusion {

bool ConnectorModel::insert(int index, int64_t stamp_ns, const tf::Pose &pose_in,
                            const Eigen::Vector3d *normal, bool valid) {
  std::lock_guard<std::mutex> lk(mu_);
  tf::Pose pose = pose_in;
  if (index < 0 || !pose.t.allFinite() || !pose.q.coeffs().allFinite() ||
      std::abs(pose.q.squaredNorm() - 1.0) > tf::kQuaternionTolerance) {
    rejected_++;
    return false;
  }
  pose.q.normalize();
  if (normal) {
    if (!normal->allFinite() || normal->norm() < 1e-9) {
      rejected_++;
      return false;
    }
    /* keep only the direction: a rotation taking z onto the normal */
    /* (Eigen's FromTwoVectors pulls in an SVD that trips GCC's maybe-uninitialized) */
    const Eigen::Vector3d n = normal->normalized(), z = Eigen::Vector3d::UnitZ();
    const double c = z.dot(n);
    if (c > -1.0 + 1e-12) {
      const Eigen::Vector3d axis = z.cross(n);
      pose.q = Eigen::Quaterniond(1.0 + c, axis.x(), axis.y(), axis.z()).normalized();
    } else {
      pose.q = Eigen::Quaterniond(0, 1, 0, 0); /* half turn about x */
    }
  }
  auto it = buffers_.find(index);
  if (it == buffers_.end())
    it = buffers_.emplace(index, tf::PoseBuffer(length_ns_)).first;
  tf::StampedPose s;
  s.stamp_ns = stamp_ns;
  s.pose = pose;
  s.valid = valid;
  if (it->second.insert(s) == tf::PoseBuffer::InsertResult::TooOld) {
    rejected_++;
    return false;
  }
  accepted_++;
  return true;
}

CommandedConnector ConnectorModel::lookup(int index, int64_t t, const tf::LookupParams &p) const {
  std::lock_guard<std::mutex> lk(mu_);
  CommandedConnector c;
  auto it = buffers_.find(index);
  if (it == buffers_.end())
    return c;
  const tf::BufferLookup b = it->second.lookup(t, p);
  c.status = b.status;
  c.age_ns = b.age_ns;
  if (b.status == tf::LookupStatus::Ok) {
    c.position = b.pose.t;
    c.normal = b.pose.q * Eigen::Vector3d::UnitZ();
  }
  return c;
}

bool ConnectorModel::known(int index) const {
  std::lock_guard<std::mutex> lk(mu_);
  return buffers_.count(index) > 0;
}

size_t ConnectorModel::size() const {
  std::lock_guard<std::mutex> lk(mu_);
  return buffers_.size();
}

} // namespace fusion
} // namespace sf
