/* A time-ordered buffer of the poses of one moving link, with interpolated lookup.
 *
 * Semantics follow ROS tf2's TimeCache and PLUS's vtkPlusBuffer (see docs/framexform.md):
 *  - samples are kept sorted by stamp; the oldest is dropped once it is more than `length`
 *    older than the newest; a sample that old on arrival is rejected (too old); an equal stamp
 *    replaces the stored sample;
 *  - lookup(t) interpolates (linear translation, SLERP rotation) between the two samples around
 *    t; within `tolerance` outside the buffered span the end sample is held; beyond it the
 *    lookup fails: in the future (or stale when the newest sample is older than `max_age`),
 *    too old; neighbours further apart than `max_gap` fail with a gap; a sample marked not
 *    valid (locator not visible) is never interpolated across.
 * Not thread-safe by itself: TransformTree locks around it. */
#pragma once

#include "tf/rigid_pose.h"

#include <cstdint>
#include <deque>

namespace sf {
namespace tf {

enum class LookupStatus {
  Ok = 0,
  NoData,       /* the link never received a sample */
  TooOld,       /* the time is before the oldest buffered sample */
  Future,       /* the time is after the newest sample (not arrived yet) */
  Stale,        /* the newest sample is older than the age limit: the stream stopped */
  Gap,          /* the samples around the time are further apart than the gap limit */
  NotVisible,   /* a sample around the time says the locator was not visible */
  OutOfVolume,  /* the locator is outside the tracker's measurement volume */
  UnknownFrame, /* a frame name that the tree does not have */
  NotConnected, /* the two frames are in different trees */
};
const char *lookupStatusName(LookupStatus s);

struct LookupParams {
  int64_t tolerance_ns = 5000000; /* 5 ms: hold an end sample this far outside the span */
  int64_t max_gap_ns = 500000000; /* 0.5 s, as PLUS's MaxAllowedTimeDifference */
  int64_t max_age_ns = 200000000; /* 0.2 s: beyond it a missing future sample means stale */
};

struct StampedPose {
  int64_t stamp_ns = 0;
  Pose pose;
  bool valid = true;
};

struct BufferLookup {
  LookupStatus status = LookupStatus::NoData;
  Pose pose;
  int64_t age_ns = -1; /* t minus the stamp of the older sample used (>= 0) */
  int64_t newest_ns = 0, oldest_ns = 0;
};

class PoseBuffer {
public:
  explicit PoseBuffer(int64_t length_ns = 10000000000LL) : length_ns_(length_ns) {}

  enum class InsertResult { Inserted, Replaced, TooOld };
  InsertResult insert(const StampedPose &s);
  BufferLookup lookup(int64_t t_ns, const LookupParams &p) const;

  bool empty() const { return samples_.empty(); }
  size_t size() const { return samples_.size(); }
  int64_t newest() const { return samples_.empty() ? 0 : samples_.back().stamp_ns; }
  int64_t oldest() const { return samples_.empty() ? 0 : samples_.front().stamp_ns; }
  void setLength(int64_t length_ns) { length_ns_ = length_ns; }
  void clear() { samples_.clear(); }

private:
  int64_t length_ns_;
  std::deque<StampedPose> samples_; /* oldest first */
};

} // namespace tf
} // namespace sf
