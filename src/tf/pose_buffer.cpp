#include "tf/pose_buffer.h"

#include <algorithm>

namespace sf {
namespace tf {

const char *lookupStatusName(LookupStatus s) {
  switch (s) {
  case LookupStatus::Ok:
    return "ok";
  case LookupStatus::NoData:
    return "no data";
  case LookupStatus::TooOld:
    return "too old";
  case LookupStatus::Future:
    return "in the future";
  case LookupStatus::Stale:
    return "stale";
  case LookupStatus::Gap:
    return "gap too large";
  case LookupStatus::NotVisible:
    return "locator not visible";
  case LookupStatus::OutOfVolume:
    return "out of the measurement volume";
  case LookupStatus::UnknownFrame:
    return "unknown frame";
  case LookupStatus::NotConnected:
    return "frames not connected";
  }
  return "?";
}

PoseBuffer::InsertResult PoseBuffer::insert(const StampedPose &s) {
  if (!samples_.empty() && s.stamp_ns < samples_.back().stamp_ns - length_ns_)
    return InsertResult::TooOld;
  InsertResult res = InsertResult::Inserted;
  if (samples_.empty() || s.stamp_ns > samples_.back().stamp_ns) {
    samples_.push_back(s); /* the common case: in order */
  } else {
    auto it = std::lower_bound(samples_.begin(), samples_.end(), s.stamp_ns,
                               [](const StampedPose &a, int64_t t) { return a.stamp_ns < t; });
    if (it != samples_.end() && it->stamp_ns == s.stamp_ns) {
      *it = s;
      res = InsertResult::Replaced;
    } else {
      samples_.insert(it, s);
    }
  }
  const int64_t keep_from = samples_.back().stamp_ns - length_ns_;
  while (samples_.size() > 1 && samples_.front().stamp_ns < keep_from)
    samples_.pop_front();
  return res;
}

BufferLookup PoseBuffer::lookup(int64_t t, const LookupParams &p) const {
  BufferLookup r;
  if (samples_.empty())
    return r;
  const StampedPose &first = samples_.front(), &last = samples_.back();
  r.newest_ns = last.stamp_ns;
  r.oldest_ns = first.stamp_ns;

  auto hold = [&](const StampedPose &s) {
    r.status = s.valid ? LookupStatus::Ok : LookupStatus::NotVisible;
    r.pose = s.pose;
    r.age_ns = std::max<int64_t>(0, t - s.stamp_ns);
    return r;
  };
  if (t >= last.stamp_ns) {
    if (t - last.stamp_ns <= p.tolerance_ns)
      return hold(last);
    r.status = t - last.stamp_ns > p.max_age_ns ? LookupStatus::Stale : LookupStatus::Future;
    r.age_ns = t - last.stamp_ns;
    return r;
  }
  if (t <= first.stamp_ns) {
    if (first.stamp_ns - t <= p.tolerance_ns)
      return hold(first);
    r.status = LookupStatus::TooOld;
    return r;
  }
  /* first.stamp < t < last.stamp: at least two samples */
  auto hi = std::upper_bound(samples_.begin(), samples_.end(), t,
                             [](int64_t v, const StampedPose &a) { return v < a.stamp_ns; });
  auto lo = hi - 1;
  r.age_ns = t - lo->stamp_ns;
  if (lo->stamp_ns == t)
    return hold(*lo);
  if (hi->stamp_ns - lo->stamp_ns > p.max_gap_ns) {
    r.status = LookupStatus::Gap;
    return r;
  }
  if (!lo->valid || !hi->valid) {
    r.status = LookupStatus::NotVisible;
    return r;
  }
  const double s = double(t - lo->stamp_ns) / double(hi->stamp_ns - lo->stamp_ns);
  r.pose = interpolate(lo->pose, hi->pose, s);
  r.status = LookupStatus::Ok;
  return r;
}

} // namespace tf
} // namespace sf
