#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "ring/ring_identity.h"

using namespace sf::ring;

namespace {
std::vector<IdentityItem> items(const std::vector<cv::Point2d> &px) {
  std::vector<IdentityItem> v;
  for (const auto &p : px) {
    IdentityItem it;
    it.px = p;
    it.size_px = 100;
    v.push_back(it);
  }
  return v;
}
int indexAt(const std::vector<IdentityItem> &v, double x) {
  for (const auto &it : v)
    if (std::abs(it.px.x - x) < 30)
      return it.index;
  return -99;
}
} // namespace

TEST(RingIdentity, NumbersFromTheBaseAndKeepsThemOverFrames) {
  RingIdentity id;
  IdentityParams p;
  p.width = 1920;
  p.height = 1080;
  p.expected = 3;
  // Arm enters from the left border: base ring nearest to it.
  double x = 0;
  auto v = items({{400, 500}, {100, 520}, {700, 470}});
  id.assign(v, p);
  EXPECT_EQ(indexAt(v, 100), 0);
  EXPECT_EQ(indexAt(v, 400), 1);
  EXPECT_EQ(indexAt(v, 700), 2);
  const unsigned id1 = v[0].track_id;
  // The arm moves right by 15 px per frame; numbers and ids stay.
  for (int f = 1; f <= 20; ++f) {
    x = 15 * f;
    v = items({{700 + x, 470}, {400 + x, 500}, {100 + x, 520}});
    id.assign(v, p);
    EXPECT_EQ(indexAt(v, 100 + x), 0);
    EXPECT_EQ(indexAt(v, 400 + x), 1);
    EXPECT_EQ(indexAt(v, 700 + x), 2);
    EXPECT_EQ(v[1].track_id, id1);
  }
  // Base ring lost (out of view, say) for 10 frames: the others keep 1 and 2.
  for (int f = 0; f < 10; ++f) {
    v = items({{700 + x, 470}, {400 + x, 500}});
    id.assign(v, p);
    EXPECT_EQ(indexAt(v, 400 + x), 1);
    EXPECT_EQ(indexAt(v, 700 + x), 2);
  }
  // Found again: number 0 and its old id.
  v = items({{100 + x, 520}, {400 + x, 500}, {700 + x, 470}});
  id.assign(v, p);
  EXPECT_EQ(indexAt(v, 100 + x), 0);
  // Middle ring lost while the arm jumps: the gap in spacing keeps the numbers (a 4-ring arm).
  id.reset();
  p.expected = 4;
  v = items({{100, 520}, {700, 470}, {1000, 460}});
  id.assign(v, p);
  EXPECT_EQ(indexAt(v, 100), 0);
  EXPECT_EQ(indexAt(v, 700), 2);
  EXPECT_EQ(indexAt(v, 1000), 3);
}

TEST(RingIdentity, BaseSideAndExpectedCount) {
  RingIdentity id;
  IdentityParams p;
  p.width = 1920;
  p.height = 1080;
  p.base_side = BaseSide::Right;
  auto v = items({{400, 500}, {100, 520}, {700, 470}});
  id.assign(v, p);
  EXPECT_EQ(indexAt(v, 700), 0);
  EXPECT_EQ(indexAt(v, 100), 2);
  id.reset();
  p.expected = 2;
  v = items({{400, 500}, {100, 520}, {700, 470}});
  id.assign(v, p);
  EXPECT_EQ(indexAt(v, 100), -1); // a third ring cannot be numbered with 2 expected
  id.reset();
  std::vector<IdentityItem> none;
  id.assign(none, p);
  EXPECT_TRUE(none.empty());
}

namespace {
// Three rings 50 mm apart along a line that starts at the left border of a 1920x1080 view,
// with 3-D centres (pinhole, f = 1000 px, 200 mm away), moving by (dx, dy) px per frame.
std::vector<IdentityItem> arm3d(double x0, double y0, const std::vector<int> &visible) {
  std::vector<IdentityItem> v;
  for (int r : visible) {
    IdentityItem it;
    it.px = {x0 + 250.0 * r, y0 - 20.0 * r};
    it.has3d = true;
    it.center = cv::Vec3d((it.px.x - 960) * 0.2, (it.px.y - 540) * 0.2, 200);
    it.size_px = 80;
    v.push_back(it);
  }
  return v;
}
int truthOf(const IdentityItem &it, double x0) {
  return static_cast<int>(std::lround((it.px.x - x0) / 250.0));
}
} // namespace

// A rendered-like sequence: the arm moves; rings are lost and found again, the middle one for a
// while (its neighbours keep their numbers, the gap is counted from the learnt 3-D spacing), the
// base one while the tip ring moves towards its old place (no takeover). Never a wrong number.
TEST(RingIdentity, SequenceWithLostRingsNeverMisnumbers) {
  RingIdentity id;
  IdentityParams p;
  p.width = 1920;
  p.height = 1080;
  p.expected = 3;
  int wrong = 0, numbered = 0, unnumbered = 0;
  auto check = [&](const std::vector<IdentityItem> &v, double x0) {
    for (const auto &it : v) {
      if (it.index < 0)
        ++unnumbered;
      else if (++numbered, it.index != truthOf(it, x0))
        ++wrong;
    }
  };
  double x0 = 150, y0 = 600;
  for (int f = 0; f < 120; ++f) {
    x0 = 150 + 300 * std::sin(f * 0.05);
    y0 = 600 + 100 * std::cos(f * 0.07);
    std::vector<int> vis = {0, 1, 2};
    if (f >= 20 && f < 35)
      vis = {0, 2}; // middle ring missed
    if (f >= 50 && f < 60)
      vis = {1, 2}; // base ring missed
    if (f >= 80 && f < 82)
      vis = {2}; // only the tip ring
    if (f == 90)
      vis = {}; // nothing at all
    auto v = arm3d(x0, y0, vis);
    id.assign(v, p);
    check(v, x0);
    if (f < 20 || (f >= 35 && f < 50)) {
      for (const auto &it : v)
        EXPECT_EQ(it.index, truthOf(it, x0)) << "frame " << f;
    }
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GT(numbered, 300); // all but a few frames are numbered
  std::printf("sequence: %d numbered (0 wrong expected: %d), %d unnumbered\n", numbered, wrong,
              unnumbered);
}

// Without history, a single ring (or a partial chain whose ends are not seen) has no safe number.
TEST(RingIdentity, AmbiguousViewsStayUnnumbered) {
  IdentityParams p;
  p.width = 1920;
  p.height = 1080;
  p.expected = 3;
  {
    RingIdentity id;
    auto v = arm3d(900, 500, {1});
    id.assign(v, p);
    EXPECT_EQ(v[0].index, -1);
  }
  {
    // Two rings, the chain leaving the image on both sides: could be 0-1 or 1-2.
    RingIdentity id;
    auto v = items({{80, 500}, {1840, 520}});
    id.assign(v, p);
    EXPECT_EQ(v[0].index, -1);
    EXPECT_EQ(v[1].index, -1);
  }
  {
    // Two rings, the tip end's continuation in view and empty: the tip end is ring 2.
    RingIdentity id;
    auto v = items({{100, 500}, {400, 500}});
    p.base_side = BaseSide::Left;
    id.assign(v, p);
    EXPECT_EQ(indexAt(v, 100), 1);
    EXPECT_EQ(indexAt(v, 400), 2);
  }
}

// The demo's case: rings 0 and 1 detected, ring 2 in view but missed by the detector, ring 0's
// base side outside the image. Green where ring 2 should be accounts for it: 0 and 1, not 1 and
// 2. Without the green (the arm ends there), the tip end is the last ring: 1 and 2.
TEST(RingIdentity, UndetectedGreenRingBeyondTheTipCounts) {
  IdentityParams p;
  p.width = 1280;
  p.height = 720;
  p.expected = 3;
  p.base_side = BaseSide::Bottom;
  cv::Mat mask(360, 640, CV_8UC1, cv::Scalar(0)); // half resolution
  p.green = &mask;
  p.green_step = 2;
  auto v = items({{479, 621}, {732, 385}});
  for (auto &it : v)
    it.size_px = 60;
  {
    RingIdentity id;
    auto w = v;
    id.assign(w, p);
    EXPECT_EQ(indexAt(w, 479), 1);
    EXPECT_EQ(indexAt(w, 732), 2);
  }
  cv::ellipse(mask, cv::Point(985 / 2, 150 / 2), cv::Size(20, 8), 30, 0, 360, 255, -1);
  {
    RingIdentity id;
    auto w = v;
    id.assign(w, p);
    EXPECT_EQ(indexAt(w, 479), 0);
    EXPECT_EQ(indexAt(w, 732), 1);
  }
}

// Isolated mask pixels (sensor noise on the dark tube at the low value threshold) beyond an end
// are not a missed ring: only a green region is.
TEST(RingIdentity, NoisePixelsBeyondAnEndAreNotAMissedRing) {
  IdentityParams p;
  p.width = 1280;
  p.height = 720;
  p.expected = 3;
  p.base_side = BaseSide::Bottom;
  cv::Mat mask(360, 640, CV_8UC1, cv::Scalar(0));
  p.green = &mask;
  p.green_step = 2;
  auto v = items({{479, 621}, {732, 385}});
  for (auto &it : v)
    it.size_px = 60;
  // 40 single pixels scattered over the place of the next ring beyond the tip (985, 150).
  cv::RNG rng(7);
  for (int i = 0; i < 40; ++i)
    mask.at<std::uint8_t>(75 + rng.uniform(-40, 40), 492 + rng.uniform(-40, 40)) = 255;
  RingIdentity id;
  auto w = v;
  id.assign(w, p);
  EXPECT_EQ(indexAt(w, 479), 1); // as with an empty mask: the tip end shows the arm's end
  EXPECT_EQ(indexAt(w, 732), 2);
}

// base_side Auto: the end beyond which the image shows the tube continuing is the base, whatever
// the border rule says; when both or neither continue, the border rule decides.
TEST(RingIdentity, TubeBeyondAnEndPicksTheBase) {
  IdentityParams p;
  p.width = 1920;
  p.height = 1080;
  p.expected = 3;
  // Border rule: the end at x = 1700 points at the nearer (right) border.
  const auto v = items({{600, 540}, {1100, 540}, {1700, 540}});
  auto run = [&](int at600, int at1700) {
    IdentityParams q = p;
    q.tube_beyond = [&](int i, const cv::Point2d &away) {
      EXPECT_GT(std::abs(away.x), 100.0); // away from the chain
      return v[i].px.x < 1000 ? at600 : at1700;
    };
    RingIdentity id;
    auto w = v;
    id.assign(w, q);
    return indexAt(w, 600);
  };
  EXPECT_EQ(run(0, 0), 2); // no evidence: the border rule
  EXPECT_EQ(run(1, 0), 0); // the tube continues past the left end: base there
  EXPECT_EQ(run(1, -1), 0);
  EXPECT_EQ(run(0, 1), 2); // past the right end: base there
  EXPECT_EQ(run(1, 1), 2); // both: the border rule
  EXPECT_EQ(run(-1, -1), 2);
}
