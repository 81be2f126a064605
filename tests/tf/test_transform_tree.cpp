/* Unit tests of the transformation tree library (src/tf). */
#include <gtest/gtest.h>

#include "tf/hand_eye.h"
#include "tf/locator_geometry.h"
#include "tf/pose_buffer.h"
#include "tf/pose_sample.h"
#include "tf/transform_tree.h"

#include <cmath>
#include <limits>
#include <random>
#include <thread>

using namespace sf::tf;

static constexpr int64_t MS = 1000000;

static Pose makePose(double ax, double ay, double az, double angle_deg, double x, double y,
                     double z) {
  Pose p;
  p.q = Eigen::Quaterniond(
      Eigen::AngleAxisd(angle_deg * M_PI / 180.0, Eigen::Vector3d(ax, ay, az).normalized()));
  p.t = Eigen::Vector3d(x, y, z);
  return p;
}

static double transDiff(const Pose &a, const Pose &b) {
  return (a.t - b.t).norm();
}
static double rotDiff(const Pose &a, const Pose &b) {
  return rotationAngleDeg(a.q, b.q);
}

TEST(RigidPose, ComposeInverse) {
  const Pose a = makePose(1, 2, 3, 40, 10, -5, 30), b = makePose(-1, 0, 2, 75, 3, 4, 5);
  const Eigen::Vector3d p(1, 2, 3);
  EXPECT_LT(((a * b) * p - a * (b * p)).norm(), 1e-12);
  EXPECT_LT((a.inverse() * (a * p) - p).norm(), 1e-12);
  double m[16];
  a.toRowMajor(m);
  Pose back;
  std::string why;
  ASSERT_TRUE(poseFromMatrix(m, &back, &why)) << why;
  EXPECT_LT(transDiff(a, back), 1e-12);
  EXPECT_LT(rotDiff(a, back), 1e-9);
}

TEST(RigidPose, RejectsBadInput) {
  Pose p;
  std::string why;
  const double pos[3] = {0, 0, 0}, nanpos[3] = {0, NAN, 0};
  const double unit[4] = {1, 0, 0, 0}, half[4] = {0.5, 0, 0, 0};
  EXPECT_TRUE(poseFromQuaternion(pos, unit, &p, &why));
  EXPECT_FALSE(poseFromQuaternion(nanpos, unit, &p, &why));
  EXPECT_FALSE(poseFromQuaternion(pos, half, &p, &why));
  double scaled[16] = {2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  EXPECT_FALSE(poseFromMatrix(scaled, &p, &why));
  double reflect[16] = {-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  EXPECT_FALSE(poseFromMatrix(reflect, &p, &why));
  double shear[16] = {1, 0.1, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  EXPECT_FALSE(poseFromMatrix(shear, &p, &why));
  double proj[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0.1, 1};
  EXPECT_FALSE(poseFromMatrix(proj, &p, &why));
  double inf[16] = {1, 0, 0, INFINITY, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  EXPECT_FALSE(poseFromMatrix(inf, &p, &why));
}

TEST(PoseBuffer, InterpolatesLinearAndSlerp) {
  PoseBuffer b;
  /* constant translation speed and constant rotation rate about one axis: exact interpolation */
  for (int i = 0; i <= 10; ++i)
    b.insert({i * 10 * MS, makePose(0, 0, 1, 3.0 * i, 2.0 * i, -1.0 * i, 100), true});
  LookupParams p;
  const BufferLookup r = b.lookup(43 * MS, p);
  ASSERT_EQ(r.status, LookupStatus::Ok);
  const Pose truth = makePose(0, 0, 1, 3.0 * 4.3, 2.0 * 4.3, -1.0 * 4.3, 100);
  EXPECT_LT(transDiff(r.pose, truth), 1e-9);
  EXPECT_LT(rotDiff(r.pose, truth), 1e-7);
  EXPECT_EQ(r.age_ns, 3 * MS);
}

TEST(PoseBuffer, TypedFailures) {
  PoseBuffer b;
  LookupParams p; /* tolerance 5 ms, gap 500 ms, age 200 ms */
  EXPECT_EQ(b.lookup(0, p).status, LookupStatus::NoData);
  b.insert({1000 * MS, Pose(), true});
  EXPECT_EQ(b.lookup(1000 * MS, p).status, LookupStatus::Ok);
  EXPECT_EQ(b.lookup(1004 * MS, p).status, LookupStatus::Ok); /* within tolerance: held */
  EXPECT_EQ(b.lookup(1010 * MS, p).status, LookupStatus::Future);
  EXPECT_EQ(b.lookup(1300 * MS, p).status, LookupStatus::Stale);
  EXPECT_EQ(b.lookup(990 * MS, p).status, LookupStatus::TooOld);
  b.insert({1600 * MS, Pose(), true}); /* 600 ms later: a gap */
  EXPECT_EQ(b.lookup(1300 * MS, p).status, LookupStatus::Gap);
  b.insert({1700 * MS, Pose(), false}); /* locator not visible */
  EXPECT_EQ(b.lookup(1650 * MS, p).status, LookupStatus::NotVisible);
  EXPECT_EQ(b.lookup(1700 * MS, p).status, LookupStatus::NotVisible);
  EXPECT_EQ(b.lookup(1600 * MS, p).status, LookupStatus::Ok);
}

TEST(PoseBuffer, OrderPruneReplace) {
  PoseBuffer b(1000 * MS);
  b.insert({100 * MS, makePose(1, 0, 0, 0, 1, 0, 0), true});
  b.insert({50 * MS, makePose(1, 0, 0, 0, 0.5, 0, 0), true}); /* out of order */
  LookupParams p;
  EXPECT_NEAR(b.lookup(75 * MS, p).pose.t.x(), 0.75, 1e-12);
  EXPECT_EQ(b.insert({100 * MS, makePose(1, 0, 0, 0, 2, 0, 0), true}),
            PoseBuffer::InsertResult::Replaced);
  EXPECT_NEAR(b.lookup(100 * MS, p).pose.t.x(), 2.0, 1e-12);
  for (int i = 2; i < 40; ++i)
    b.insert({i * 100 * MS, Pose(), true});
  EXPECT_GE(b.oldest(), b.newest() - 1000 * MS);
  EXPECT_LE(b.size(), 11u);
  EXPECT_EQ(b.insert({100 * MS, Pose(), true}), PoseBuffer::InsertResult::TooOld);
}

/* The design's tree: tracker -> endoscope_locator -> camera, tracker -> base_locator -> sf_base */
struct DesignTree : ::testing::Test {
  TransformTree tree;
  int endo = -1, base = -1;
  Pose hand_eye = makePose(1, 1, 0, 20, 5, -3, 120);
  Pose base_reg = makePose(0, 1, 0, -15, 30, 10, -40);
  void SetUp() override {
    for (const char *f : {"tracker", "endoscope_locator", "camera", "base_locator", "sf_base"})
      tree.addFrame(f);
    tree.restrictFrames(true);
    tree.addStatic("endoscope_locator", "camera", hand_eye);
    tree.addStatic("base_locator", "sf_base", base_reg);
    endo = tree.addMoving("tracker", "endoscope_locator");
    base = tree.addMoving("tracker", "base_locator");
  }
  static Pose endoAt(double t) {
    return makePose(0.3, 1, 0.2, 10 + 20 * t, -50 + 40 * t, 20 * t, 1200 - 30 * t);
  }
  static Pose baseAt(double t) { return makePose(1, 0, 0, 5 + 2 * t, 100, 50 + 5 * t, 1500); }
};

TEST_F(DesignTree, ChainAtOneTime) {
  for (int i = 0; i <= 100; ++i) {
    const double t = i * 0.011; /* 90 Hz tracker */
    ASSERT_TRUE(tree.insert(endo, int64_t(t * 1e9), endoAt(t)));
    ASSERT_TRUE(tree.insert(base, int64_t(t * 1e9), baseAt(t)));
  }
  LookupParams p;
  for (double t : {0.1234, 0.5, 0.777}) {
    const TreeLookup r = tree.lookup("sf_base", "camera", int64_t(t * 1e9), p);
    ASSERT_TRUE(r.ok()) << r.message;
    const Pose truth = (baseAt(t) * base_reg).inverse() * endoAt(t) * hand_eye;
    EXPECT_LT(transDiff(r.pose, truth), 1e-6);
    EXPECT_LT(rotDiff(r.pose, truth), 1e-6);
    EXPECT_GE(r.age_ns, 0);
    EXPECT_LE(r.age_ns, 11 * MS);
    /* and the inverse direction */
    const TreeLookup inv = tree.lookup("camera", "sf_base", int64_t(t * 1e9), p);
    ASSERT_TRUE(inv.ok());
    EXPECT_LT(transDiff(inv.pose, truth.inverse()), 1e-6);
  }
  /* static only chain works at any time */
  EXPECT_TRUE(tree.lookup("endoscope_locator", "camera", 123456789000LL, p).ok());
  /* identity */
  const TreeLookup self = tree.lookup("camera", "camera", 0, p);
  ASSERT_TRUE(self.ok());
  EXPECT_LT(self.pose.t.norm(), 1e-12);
}

TEST_F(DesignTree, FailuresNameTheLink) {
  LookupParams p;
  TreeLookup r = tree.lookup("sf_base", "camera", 0, p);
  EXPECT_EQ(r.status, LookupStatus::NoData);
  EXPECT_NE(r.message.find("tracker -> "), std::string::npos);
  tree.insert(endo, 0, endoAt(0));
  r = tree.lookup("sf_base", "camera", 0, p);
  EXPECT_EQ(r.status, LookupStatus::NoData);
  EXPECT_EQ(r.link, "tracker -> base_locator");
  EXPECT_EQ(tree.lookup("sf_base", "nowhere", 0, p).status, LookupStatus::UnknownFrame);
}

TEST_F(DesignTree, RejectsAndCounts) {
  const double nanpos[3] = {NAN, 0, 0}, pos[3] = {0, 0, 0};
  const double q[4] = {1, 0, 0, 0}, badq[4] = {1, 1, 0, 0};
  EXPECT_FALSE(tree.insertQuaternion(endo, 0, nanpos, q));
  EXPECT_FALSE(tree.insertQuaternion(endo, 0, pos, badq));
  double scaled[16] = {1.1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  EXPECT_FALSE(tree.insertMatrix(endo, 0, scaled));
  Pose nanpose;
  nanpose.t.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(tree.insert(endo, 0, nanpose));
  EXPECT_TRUE(tree.insertQuaternion(endo, 0, pos, q));
  EXPECT_FALSE(tree.insert(endo, -20000 * MS, Pose())); /* older than 10 s */
  for (const auto &l : tree.links())
    if (l.child == "endoscope_locator") {
      EXPECT_EQ(l.stats.rejected_invalid, 4u);
      EXPECT_EQ(l.stats.rejected_old, 1u);
      EXPECT_EQ(l.stats.accepted, 1u);
    }
  /* nothing of the rejected samples is in the buffer */
  const TreeLookup r = tree.lookup("tracker", "endoscope_locator", 0, LookupParams());
  ASSERT_TRUE(r.ok());
  EXPECT_LT(r.pose.t.norm(), 1e-12);
}

TEST_F(DesignTree, StructureErrors) {
  EXPECT_THROW(tree.addStatic("camera", "tracker", Pose()), std::invalid_argument); /* cycle */
  EXPECT_THROW(tree.addStatic("sf_base", "camera", Pose()), std::invalid_argument); /* 2 parents */
  EXPECT_THROW(tree.addStatic("camera", "camera", Pose()), std::invalid_argument);
  EXPECT_THROW(tree.addMoving("tracker", "typo_frame"), std::invalid_argument); /* unknown */
  TransformTree open;
  open.addStatic("a", "b", Pose());
  open.addStatic("b", "c", Pose());
  EXPECT_THROW(open.addStatic("c", "a", Pose()), std::invalid_argument); /* longer cycle */
  open.addStatic("x", "y", Pose());
  EXPECT_EQ(open.lookup("a", "y", 0, LookupParams()).status, LookupStatus::NotConnected);
}

TEST_F(DesignTree, LatencyShiftsStamps) {
  TransformTree t2;
  const int l = t2.addMoving("tracker", "endoscope_locator", 40 * MS);
  /* a stream that arrives stamped 40 ms late */
  for (int i = 0; i < 50; ++i) {
    const double t = i * 0.01;
    t2.insert(l, int64_t(t * 1e9) + 40 * MS, endoAt(t));
  }
  const TreeLookup r = t2.lookup("tracker", "endoscope_locator", 200 * MS, LookupParams());
  ASSERT_TRUE(r.ok());
  EXPECT_LT(transDiff(r.pose, endoAt(0.2)), 1e-9);
}

TEST_F(DesignTree, MeasurementVolume) {
  tree.setMeasurementVolume("tracker", Eigen::Vector3d(-400, -400, 900),
                            Eigen::Vector3d(400, 400, 2400));
  tree.insert(endo, 0, endoAt(0));
  tree.insert(base, 0, makePose(1, 0, 0, 0, 0, 0, 500)); /* too close to the camera bar */
  const TreeLookup r = tree.lookup("sf_base", "camera", 0, LookupParams());
  EXPECT_EQ(r.status, LookupStatus::OutOfVolume);
  EXPECT_NE(r.message.find("base_locator"), std::string::npos);
}

TEST_F(DesignTree, WaitForFutureSample) {
  tree.insert(endo, 0, endoAt(0));
  tree.insert(base, 0, baseAt(0));
  TransformTree::Path path;
  TreeLookup fail;
  ASSERT_TRUE(tree.resolve("sf_base", "camera", &path, &fail));
  std::thread feeder([this] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    tree.insert(endo, 100 * MS, endoAt(0.1));
    tree.insert(base, 100 * MS, baseAt(0.1));
  });
  const TreeLookup r = tree.lookupWait(path, 50 * MS, LookupParams(), 2000 * MS);
  feeder.join();
  EXPECT_TRUE(r.ok()) << r.message;
  /* no sample will come: bounded wait, then Future */
  const auto t0 = std::chrono::steady_clock::now();
  const TreeLookup f = tree.lookupWait(path, 150 * MS, LookupParams(), 30 * MS);
  const double waited =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(f.status, LookupStatus::Future);
  EXPECT_LT(waited, 1.0);
}

TEST(PoseCsv, ParsesAndRejects) {
  CsvLayout l;
  std::string why;
  ASSERT_TRUE(parsePoseCsvHeader("time,name,parent,x,y,z,qw,qx,qy,qz,valid", &l, &why));
  PoseSample s;
  ASSERT_TRUE(parsePoseCsvLine("1.25,endoscope_locator,tracker,1,2,3,1,0,0,0,1", l, &s, &why));
  EXPECT_EQ(s.name, "endoscope_locator");
  EXPECT_DOUBLE_EQ(s.time_s, 1.25);
  EXPECT_TRUE(s.valid);
  ASSERT_TRUE(parsePoseCsvLine("1.25,a,b,1,2,3,1,0,0,0,0", l, &s, &why));
  EXPECT_FALSE(s.valid);
  EXPECT_FALSE(parsePoseCsvLine("1.25,a,b,1,2,x,1,0,0,0", l, &s, &why));
  EXPECT_FALSE(parsePoseCsvLine("1.25,a,b,1,2", l, &s, &why));
  EXPECT_FALSE(parsePoseCsvLine("nan(,a,b,1,2,3,1,0,0,0,1", l, &s, &why));
  EXPECT_FALSE(parsePoseCsvHeader("t,n,p", &l, &why));
  EXPECT_EQ(connectorIndex("connector3"), 3);
  EXPECT_EQ(connectorIndex("connector"), -1);
  EXPECT_EQ(connectorIndex("connectorX"), -1);
  /* random lines never crash */
  ASSERT_TRUE(parsePoseCsvHeader("time,name,parent,x,y,z,qw,qx,qy,qz", &l, &why));
  std::mt19937 rng(7);
  for (int i = 0; i < 20000; ++i) {
    std::string line(rng() % 80, ' ');
    for (char &c : line)
      c = char(rng() % 256);
    if (i % 2)
      for (int k = 0; k < 9; ++k)
        line[rng() % std::max<size_t>(1, line.size())] = ',';
    parsePoseCsvLine(line, l, &s, &why);
  }
}

TEST(LocatorGeometry, Table81) {
  LocatorDefinition good{"endo", 10, {{0, 0, 0}, {60, 0, 0}, {0, 50, 0}, {25, 20, 40}}};
  for (const auto &i : checkLocatorGeometry(good))
    ADD_FAILURE() << i.message;
  auto hasError = [](const LocatorDefinition &d) {
    for (const auto &i : checkLocatorGeometry(d))
      if (i.error)
        return true;
    return false;
  };
  auto hasWarning = [](const LocatorDefinition &d) {
    for (const auto &i : checkLocatorGeometry(d))
      if (!i.error)
        return true;
    return false;
  };
  LocatorDefinition two{"two", 10, {{0, 0, 0}, {60, 0, 0}}};
  EXPECT_TRUE(hasError(two));
  LocatorDefinition three{"three", 10, {{0, 0, 0}, {60, 0, 0}, {0, 50, 0}}};
  EXPECT_FALSE(hasError(three));
  EXPECT_TRUE(hasWarning(three)); /* 3 markers, coplanar */
  LocatorDefinition close{"close", 10, {{0, 0, 0}, {15, 0, 0}, {0, 50, 0}, {25, 20, 40}}};
  EXPECT_TRUE(hasError(close));
  LocatorDefinition line{"line", 10, {{0, 0, 0}, {30, 0, 0}, {60, 0, 0}, {90, 0, 0}}};
  EXPECT_TRUE(hasError(line));
  LocatorDefinition flat{"flat", 10, {{0, 0, 0}, {80, 0, 0}, {0, 80, 0}, {25, 25, 0}}};
  EXPECT_FALSE(hasError(flat));
  EXPECT_TRUE(hasWarning(flat));
  /* two crossing segments (0-2 and 1-3 of a square meet at the centre) */
  LocatorDefinition cross{"cross", 10, {{0, 0, 0}, {60, 0, 0}, {60, 60, 0}, {0, 60, 3}}};
  EXPECT_TRUE(hasError(cross));
  LocatorDefinition big{"big", 14, {{0, 0, 0}, {60, 0, 0}, {0, 50, 0}, {25, 20, 40}}};
  EXPECT_TRUE(hasWarning(big));
  EXPECT_NEAR(segmentDistance({0, 0, 0}, {10, 0, 0}, {5, 3, 0}, {5, 3, 10}), 3.0, 1e-12);
}

TEST(HandEye, RecoversKnownTransform) {
  const Pose x = makePose(0.2, 1, 0.1, 25, 4, -6, 150);    /* locator <- camera */
  const Pose board = makePose(1, 0, 0, 180, 10, 20, 1300); /* tracker <- board */
  std::vector<HandEyePair> pairs;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 12; ++i) {
    HandEyePair p;
    p.tracker_from_locator =
        makePose(u(rng), u(rng), u(rng), 20 * u(rng), 50 * u(rng), 50 * u(rng), 1000 + 50 * u(rng));
    p.camera_from_board = x.inverse() * p.tracker_from_locator.inverse() * board;
    pairs.push_back(p);
  }
  const auto results = calibrateHandEyeAll(pairs);
  ASSERT_EQ(results.size(), 5u);
  for (const auto &r : results) {
    ASSERT_TRUE(r.ok) << r.method << ": " << r.error;
    EXPECT_LT(transDiff(r.locator_from_camera, x), 1e-3) << r.method;
    EXPECT_LT(rotDiff(r.locator_from_camera, x), 1e-3) << r.method;
    EXPECT_LT(r.rms_translation_mm, 1e-2) << r.method;
  }
  double rt, rr;
  handEyeResiduals(pairs, makePose(0, 0, 1, 3, 6, -6, 150), &rt, &rr); /* wrong X: spread */
  EXPECT_GT(rt, 1.0);
  pairs.resize(2);
  for (const auto &r : calibrateHandEyeAll(pairs))
    EXPECT_FALSE(r.ok);
}
