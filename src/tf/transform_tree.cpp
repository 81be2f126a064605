#include "tf/transform_tree.h"

#include <chrono>
#include <stdexcept>

namespace sf {
namespace tf {

TransformTree::TransformTree(int64_t buffer_length_ns) : buffer_length_ns_(buffer_length_ns) {}

int TransformTree::frameIndex(const std::string &name) const {
  auto it = frame_index_.find(name);
  return it == frame_index_.end() ? -1 : it->second;
}

int TransformTree::addFrame(const std::string &name) {
  std::lock_guard<std::mutex> lk(mu_);
  if (name.empty())
    throw std::invalid_argument("a frame name must not be empty");
  int i = frameIndex(name);
  if (i >= 0)
    return i;
  frames_.push_back({name, -1});
  frame_index_[name] = int(frames_.size()) - 1;
  return int(frames_.size()) - 1;
}

bool TransformTree::hasFrame(const std::string &name) const {
  std::lock_guard<std::mutex> lk(mu_);
  return frameIndex(name) >= 0;
}

std::string TransformTree::linkName(int link) const {
  const Link &l = links_[link];
  return frames_[l.parent].name + " -> " + frames_[l.child].name;
}

/* Called with mu_ held. */
int TransformTree::linkFor(const std::string &parent, const std::string &child, bool is_static) {
  if (parent == child)
    throw std::invalid_argument("link \"" + parent + " -> " + child + "\" joins a frame to itself");
  auto frame = [&](const std::string &n) {
    int i = frameIndex(n);
    if (i >= 0)
      return i;
    if (restrict_frames_ || n.empty())
      throw std::invalid_argument("unknown frame \"" + n + "\" in link \"" + parent + " -> " +
                                  child + "\" (not in the frame list)");
    frames_.push_back({n, -1});
    frame_index_[n] = int(frames_.size()) - 1;
    return int(frames_.size()) - 1;
  };
  const int p = frame(parent), c = frame(child);
  if (frames_[c].parent_link >= 0)
    throw std::invalid_argument("frame \"" + child + "\" already has the parent \"" +
                                frames_[links_[frames_[c].parent_link].parent].name +
                                "\"; a tree gives each frame one "
                                "parent (link \"" +
                                parent + " -> " + child + "\")");
  /* Walking up from the new parent must not reach the child, or the link closes a cycle. */
  for (int f = p, depth = 0; f >= 0 && depth <= int(frames_.size()); ++depth) {
    if (f == c)
      throw std::invalid_argument("link \"" + parent + " -> " + child +
                                  "\" would close a cycle in the transformation tree");
    const int l = frames_[f].parent_link;
    f = l >= 0 ? links_[l].parent : -1;
  }
  Link link;
  link.parent = p;
  link.child = c;
  link.is_static = is_static;
  link.buffer.setLength(buffer_length_ns_);
  links_.push_back(std::move(link));
  frames_[c].parent_link = int(links_.size()) - 1;
  return int(links_.size()) - 1;
}

void TransformTree::addStatic(const std::string &parent, const std::string &child,
                              const Pose &pose) {
  std::lock_guard<std::mutex> lk(mu_);
  const int l = linkFor(parent, child, true);
  links_[l].static_pose = pose;
}

int TransformTree::addMoving(const std::string &parent, const std::string &child,
                             int64_t latency_ns) {
  std::lock_guard<std::mutex> lk(mu_);
  const int l = linkFor(parent, child, false);
  links_[l].latency_ns = latency_ns;
  return l;
}

void TransformTree::setMeasurementVolume(const std::string &frame, const Eigen::Vector3d &min,
                                         const Eigen::Vector3d &max) {
  std::lock_guard<std::mutex> lk(mu_);
  const int f = frameIndex(frame);
  if (f < 0)
    throw std::invalid_argument("measurement volume: unknown frame \"" + frame + "\"");
  if (!(min.array() < max.array()).all())
    throw std::invalid_argument("measurement volume: min must be below max on every axis");
  volume_frame_ = f;
  volume_min_ = min;
  volume_max_ = max;
}

int TransformTree::movingLinkForChild(const std::string &child) const {
  std::lock_guard<std::mutex> lk(mu_);
  const int c = frameIndex(child);
  if (c < 0)
    return -1;
  const int l = frames_[c].parent_link;
  return l >= 0 && !links_[l].is_static ? l : -1;
}

int64_t TransformTree::linkLatency(int link) const {
  std::lock_guard<std::mutex> lk(mu_);
  return link >= 0 && link < int(links_.size()) ? links_[link].latency_ns : 0;
}

bool TransformTree::insert(int link, int64_t stamp_ns, const Pose &pose, bool valid) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (link < 0 || link >= int(links_.size()) || links_[link].is_static)
      return false;
    Link &l = links_[link];
    if (!pose.t.allFinite() || !pose.q.coeffs().allFinite() ||
        std::abs(pose.q.squaredNorm() - 1.0) > kQuaternionTolerance) {
      l.stats.rejected_invalid++;
      l.stats.last_rejection = "non-finite position or non-unit quaternion";
      return false;
    }
    StampedPose s;
    s.stamp_ns = stamp_ns - l.latency_ns; /* the sample describes the scene this much earlier */
    s.pose = pose;
    s.pose.q.normalize();
    s.valid = valid;
    switch (l.buffer.insert(s)) {
    case PoseBuffer::InsertResult::TooOld:
      l.stats.rejected_old++;
      l.stats.last_rejection = "older than the buffer length";
      return false;
    case PoseBuffer::InsertResult::Replaced:
      l.stats.replaced++;
      break;
    case PoseBuffer::InsertResult::Inserted:
      break;
    }
    l.stats.accepted++;
    l.stats.newest_ns = l.buffer.newest();
    l.stats.buffered = l.buffer.size();
  }
  cv_.notify_all();
  return true;
}

void TransformTree::countRejected(int link, const std::string &why) {
  std::lock_guard<std::mutex> lk(mu_);
  if (link < 0 || link >= int(links_.size()))
    return;
  links_[link].stats.rejected_invalid++;
  links_[link].stats.last_rejection = why;
}

bool TransformTree::insertQuaternion(int link, int64_t stamp_ns, const double pos[3],
                                     const double wxyz[4], bool valid) {
  Pose p;
  std::string why;
  if (!poseFromQuaternion(pos, wxyz, &p, &why)) {
    countRejected(link, why);
    return false;
  }
  return insert(link, stamp_ns, p, valid);
}

bool TransformTree::insertMatrix(int link, int64_t stamp_ns, const double m[16], bool valid) {
  Pose p;
  std::string why;
  if (!poseFromMatrix(m, &p, &why)) {
    countRejected(link, why);
    return false;
  }
  return insert(link, stamp_ns, p, valid);
}

bool TransformTree::resolve(const std::string &target, const std::string &source, Path *path,
                            TreeLookup *failure) const {
  std::lock_guard<std::mutex> lk(mu_);
  const int t = frameIndex(target), s = frameIndex(source);
  if (t < 0 || s < 0) {
    failure->status = LookupStatus::UnknownFrame;
    failure->message = "the transformation tree has no frame \"" + (t < 0 ? target : source) + "\"";
    return false;
  }
  auto chain = [&](int f) {
    std::vector<int> frames_up{f};
    while (frames_[f].parent_link >= 0) {
      f = links_[frames_[f].parent_link].parent;
      frames_up.push_back(f);
    }
    return frames_up;
  };
  const std::vector<int> cs = chain(s), ct = chain(t);
  /* The common ancestor is the first frame of the source chain that is in the target chain. */
  size_t is = 0, it = 0;
  bool found = false;
  for (is = 0; is < cs.size() && !found; ++is)
    for (it = 0; it < ct.size(); ++it)
      if (cs[is] == ct[it]) {
        found = true;
        break;
      }
  if (!found) {
    failure->status = LookupStatus::NotConnected;
    failure->message = "frames \"" + target + "\" and \"" + source +
                       "\" are not part of the same tree (no chain of links joins them)";
    return false;
  }
  --is; /* the loop incremented past the match */
  path->up_source.clear();
  path->up_target.clear();
  for (size_t k = 0; k < is; ++k)
    path->up_source.push_back(frames_[cs[k]].parent_link);
  for (size_t k = 0; k < it; ++k)
    path->up_target.push_back(frames_[ct[k]].parent_link);
  path->target = target;
  path->source = source;
  return true;
}

bool TransformTree::evalLink(int link, int64_t t, const LookupParams &p, Pose *out, int64_t *age,
                             TreeLookup *failure) const {
  const Link &l = links_[link];
  if (l.is_static) {
    *out = l.static_pose;
    return true;
  }
  const BufferLookup b = l.buffer.lookup(t, p);
  if (b.status == LookupStatus::Ok && l.parent == volume_frame_) {
    if (!((b.pose.t.array() >= volume_min_.array()).all() &&
          (b.pose.t.array() <= volume_max_.array()).all())) {
      failure->status = LookupStatus::OutOfVolume;
      failure->link = linkName(link);
      failure->age_ns = b.age_ns;
      failure->message = "\"" + frames_[l.child].name +
                         "\" is outside the tracker's measurement "
                         "volume";
      return false;
    }
  }
  if (b.status != LookupStatus::Ok) {
    failure->status = b.status;
    failure->link = linkName(link);
    failure->age_ns = b.age_ns;
    const double ms = 1e-6;
    switch (b.status) {
    case LookupStatus::NoData:
      failure->message = "no pose received yet for \"" + linkName(link) + "\"";
      break;
    case LookupStatus::Stale:
      failure->message = "the newest pose of \"" + linkName(link) + "\" is " +
                         std::to_string(int64_t((t - b.newest_ns) * ms)) +
                         " ms older than the frame "
                         "(stream stopped?)";
      break;
    case LookupStatus::Future:
      failure->message = "no pose of \"" + linkName(link) +
                         "\" at or after the frame time "
                         "yet (newest is " +
                         std::to_string(int64_t((t - b.newest_ns) * ms)) + " ms older)";
      break;
    case LookupStatus::TooOld:
      failure->message = "the frame is older than the buffered poses of \"" + linkName(link) +
                         "\" (oldest is " + std::to_string(int64_t((b.oldest_ns - t) * ms)) +
                         " ms newer)";
      break;
    case LookupStatus::Gap:
      failure->message = "the poses of \"" + linkName(link) +
                         "\" around the frame time are "
                         "further apart than the gap limit";
      break;
    case LookupStatus::NotVisible:
      failure->message = "the tracker reported \"" + frames_[l.child].name +
                         "\" not visible around the frame time";
      break;
    default:
      failure->message = lookupStatusName(b.status);
      break;
    }
    return false;
  }
  *out = b.pose;
  *age = std::max(*age, b.age_ns);
  return true;
}

TreeLookup TransformTree::lookupLocked(const Path &path, int64_t t, const LookupParams &p) const {
  TreeLookup r;
  int64_t age = -1;
  Pose a_src, a_tgt, lp;
  for (int l : path.up_source) {
    if (!evalLink(l, t, p, &lp, &age, &r))
      return r;
    a_src = lp * a_src;
  }
  for (int l : path.up_target) {
    if (!evalLink(l, t, p, &lp, &age, &r))
      return r;
    a_tgt = lp * a_tgt;
  }
  r.status = LookupStatus::Ok;
  r.pose = a_tgt.inverse() * a_src;
  r.age_ns = age;
  return r;
}

TreeLookup TransformTree::lookup(const Path &path, int64_t t, const LookupParams &p) const {
  std::lock_guard<std::mutex> lk(mu_);
  return lookupLocked(path, t, p);
}

TreeLookup TransformTree::lookup(const std::string &target, const std::string &source, int64_t t,
                                 const LookupParams &p) const {
  Path path;
  TreeLookup r;
  if (!resolve(target, source, &path, &r))
    return r;
  return lookup(path, t, p);
}

TreeLookup TransformTree::lookupWait(const Path &path, int64_t t, const LookupParams &p,
                                     int64_t wait_ns) const {
  std::unique_lock<std::mutex> lk(mu_);
  TreeLookup r = lookupLocked(path, t, p);
  if (r.status != LookupStatus::Future || wait_ns <= 0)
    return r;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::nanoseconds(wait_ns);
  while (r.status == LookupStatus::Future) {
    if (cv_.wait_until(lk, deadline) == std::cv_status::timeout) {
      r = lookupLocked(path, t, p);
      break;
    }
    r = lookupLocked(path, t, p);
  }
  return r;
}

std::vector<LinkInfo> TransformTree::links() const {
  std::lock_guard<std::mutex> lk(mu_);
  std::vector<LinkInfo> out;
  for (const Link &l : links_)
    out.push_back(
        {frames_[l.parent].name, frames_[l.child].name, l.is_static, l.latency_ns, l.stats});
  return out;
}

} // namespace tf
} // namespace sf
