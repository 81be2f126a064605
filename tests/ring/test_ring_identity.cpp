#include <gtest/gtest.h>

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
  // Middle ring lost while the arm jumps: the gap in spacing keeps the numbers.
  id.reset();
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
