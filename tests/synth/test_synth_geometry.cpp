// Geometry of the synthetic scenes: PCC kinematics, exact circle projection, scene files,
// perturbations and the consistency of the tracking tree.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <random>

#include "synth/circle_projection.h"
#include "synth/pcc_arm.h"
#include "synth/pose_streams.h"
#include "synth/scene.h"
#include "synth/scene_motion.h"

using namespace sf::synth;

TEST(PccBackbone, ConstantCurvatureSegmentIsACircularArc) {
  const double k = 0.02, L = 60, phi = 35;
  PccBackbone b({{L, k, phi}}, 10, 5);
  const cv::Vec3d centre(std::cos(phi * CV_PI / 180) / k, std::sin(phi * CV_PI / 180) / k, 0);
  for (double s = 0; s <= L; s += 5) {
    const BackboneFrame f = b.frame(s);
    EXPECT_NEAR(cv::norm(f.p - centre), 1.0 / k, 1e-9); // on the circle of radius 1/k
    // Orthonormal frame, tangent perpendicular to the radius.
    const cv::Matx33d I = f.R.t() * f.R;
    for (int i = 0; i < 9; ++i)
      EXPECT_NEAR(I.val[i], (i % 4 == 0) ? 1.0 : 0.0, 1e-12);
    EXPECT_NEAR(f.tangent().dot(f.p - centre), 0.0, 1e-9);
  }
  // The bend angle is k L; the end lies in the bending plane.
  EXPECT_NEAR(std::acos(b.frame(L).tangent()[2]), k * L, 1e-9);
  // Extensions are straight along the end tangents.
  EXPECT_NEAR(cv::norm(b.point(-10) - cv::Vec3d(0, 0, -10)), 0, 1e-12);
  EXPECT_NEAR(cv::norm(b.point(L + 5) - (b.point(L) + 5 * b.frame(L).tangent())), 0, 1e-9);
}

TEST(PccBackbone, ContinuousAcrossConnectors) {
  PccBackbone b({{50, 0.01, 0}, {40, 0.03, 120}, {30, 0.0, 0}, {35, 0.02, 250}}, 0, 0);
  for (size_t i = 1; i < 4; ++i) {
    const double s = b.connectorS(i);
    const BackboneFrame a = b.frame(s - 1e-9), c = b.frame(s + 1e-9);
    EXPECT_NEAR(cv::norm(a.p - c.p), 0, 1e-7);
    EXPECT_NEAR(cv::norm(a.tangent() - c.tangent()), 0, 1e-7);
  }
  // Arc length parametrisation: |dp/ds| = 1.
  for (double s = 1; s < b.totalLength() - 1; s += 7.3) {
    const double h = 1e-5;
    EXPECT_NEAR(cv::norm(b.point(s + h) - b.point(s - h)) / (2 * h), 1.0, 1e-6);
  }
}

TEST(CircleProjection, ProjectedCirclePointsLieOnTheConic) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  int n_valid = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const cv::Vec3d c(40 * U(rng), 30 * U(rng), 120 + 60 * U(rng));
    const cv::Vec3d n = cv::normalize(cv::Vec3d(U(rng), U(rng), U(rng)));
    const double r = 7;
    if (std::abs(n.dot(cv::normalize(c))) < 0.02)
      continue; // seen exactly edge-on the image degenerates to a segment
    const ProjectedEllipse e = projectCircle(c, n, r, cam);
    ASSERT_TRUE(e.valid);
    ++n_valid;
    cv::Vec3d a = n.cross(cv::Vec3d(0.3, 1, 0.2));
    a = cv::normalize(a);
    const cv::Vec3d b = n.cross(a);
    for (int j = 0; j < 36; ++j) {
      const double th = 2 * CV_PI * j / 36;
      const cv::Vec3d p = c + r * (std::cos(th) * a + std::sin(th) * b);
      const cv::Point2d px = cam.project(cv::Point3d(p[0], p[1], p[2]));
      // Geometric distance to the conic and to the parametric ellipse.
      EXPECT_LT(conicDistance(e.conic, px.x, px.y), 1e-6);
      const double ca = std::cos(e.angle_deg * CV_PI / 180),
                   sa = std::sin(e.angle_deg * CV_PI / 180);
      const double dx = px.x - e.cx, dy = px.y - e.cy;
      const double u = (ca * dx + sa * dy) / e.a, v = (-sa * dx + ca * dy) / e.b;
      EXPECT_NEAR(u * u + v * v, 1.0, 1e-7);
    }
    // The disc's interior is negative: the projected centre is inside the cone.
    const cv::Point2d pc = cam.project(cv::Point3d(c[0], c[1], c[2]));
    EXPECT_LT(conicValue(e.conic, pc.x, pc.y), 0);
    EXPECT_GE(e.a, e.b);
  }
  EXPECT_GT(n_valid, 190);
}

TEST(CircleProjection, CircleCrossingTheImagePlaneIsNotAnEllipse) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(640, 480, 70);
  EXPECT_FALSE(projectCircle({0, 0, 3}, {1, 0, 0}, 7, cam).valid);
  EXPECT_FALSE(projectCircle({0, 0, -50}, {0, 0, 1}, 7, cam).valid);
  EXPECT_TRUE(projectCircle({0, 0, 50}, {0, 0, 1}, 7, cam).valid);
}

static std::string errorOf(const std::string &json) {
  try {
    parseScene(json, "test.json");
  } catch (const std::exception &e) {
    return e.what();
  }
  return "";
}

TEST(SceneFile, ParsesAndRoundTrips) {
  const Scene s = parseScene(R"({"seed": 42, "arm": {"segments": [
      {"length": 40, "curvature": 0.01, "phi": 30}, {"length": 45, "curvature": 0.02, "phi": 90},
      {"length": 30, "curvature": 0.0, "phi": 0}], "diameter": 12},
      "sensor": {"noise": 0, "alternate": true},
      "perturbations": [{"start": 1, "end": 2, "amount_mm": 4}]})");
  EXPECT_EQ(s.seed, 42u);
  ASSERT_EQ(s.arm.segments.size(), 3u);
  EXPECT_DOUBLE_EQ(s.arm.segments[1].curvature, 0.02);
  EXPECT_DOUBLE_EQ(s.arm.diameter, 12);
  EXPECT_TRUE(s.sensor.alternate);
  ASSERT_EQ(s.perturbations.size(), 1u);
  const Scene r = parseScene(sceneToJson(s));
  EXPECT_EQ(sceneToJson(r), sceneToJson(s));
}

TEST(SceneFile, ErrorsNameTheField) {
  EXPECT_NE(errorOf("{\"arm\": {\"segments\": [{\"length\": \"long\"}]}}")
                .find("'arm.segments[0].length' must be a number"),
            std::string::npos);
  EXPECT_NE(errorOf("{\"arm\": {\"diameterr\": 14}}").find("'arm.diameterr' is not a known field"),
            std::string::npos);
  EXPECT_NE(errorOf("{\"arm\": {\"segments\": [{}, {\"curvature\": 0.5}]}}")
                .find("'arm.segments[1].curvature'"),
            std::string::npos);
  EXPECT_NE(errorOf("{\"camera\": {\"hfov\": 500}}").find("'camera.hfov' must be between"),
            std::string::npos);
  EXPECT_NE(errorOf("{\"camera\": {\"position\": [1, 2]}}").find("'camera.position'"),
            std::string::npos);
  EXPECT_NE(errorOf("{\"perturbations\": [{\"start\": 3}]}").find("'perturbations[0].end'"),
            std::string::npos);
  EXPECT_NE(errorOf("{\"arm\": {\"segments\": [1, 2, 3, 4, 5]}}").find("'arm.segments'"),
            std::string::npos);
  EXPECT_NE(errorOf("{\"seed\": 1,, }").find("test.json: not valid JSON"), std::string::npos);
  EXPECT_NE(errorOf("not json").find("test.json"), std::string::npos);
  EXPECT_NE(errorOf("{\"seed\": null}").find("null"), std::string::npos);
  EXPECT_NE(errorOf("{\"seed\": 1}\n}").find("line 2"), std::string::npos);
  EXPECT_NE(errorOf("{\"camera\": {\"target\": [-100, -40, -20]}}").find("'camera.target'"),
            std::string::npos);
  EXPECT_THROW(loadScene("/nonexistent/scene.json"), std::runtime_error);
}

TEST(SceneMotion, PerturbationMovesTheTipByTheScriptedAmount) {
  Scene s;
  Perturbation p;
  p.start_s = 1.0;
  p.end_s = 2.0;
  p.ramp_s = 0.2;
  p.amount_mm = 6.0;
  s.perturbations.push_back(p);
  const SceneState before = evaluateScene(s, 0.5), during = evaluateScene(s, 1.5),
                   ramp = evaluateScene(s, 1.1);
  EXPECT_NEAR(before.perturbation_mm, 0.0, 1e-12);
  EXPECT_NEAR(during.perturbation_mm, 6.0, 1e-6);
  EXPECT_GT(ramp.perturbation_mm, 0.5);
  EXPECT_LT(ramp.perturbation_mm, 6.0);
  // The commanded shape is what the motion script says, perturbed or not.
  Scene quiet = s;
  quiet.perturbations.clear();
  const SceneState ref = evaluateScene(quiet, 1.5);
  const double L = ref.commanded.totalLength();
  EXPECT_NEAR(cv::norm(during.commanded.point(L) - ref.commanded.point(L)), 0, 1e-12);
  EXPECT_NEAR(cv::norm(during.actual.point(L) - during.commanded.point(L)), 6.0, 1e-6);
}

TEST(SceneMotion, TrackingTreeIsConsistentWithTheCameraPose) {
  Scene s;
  for (double t : {0.0, 0.7, 3.1}) {
    const SceneState st = evaluateScene(s, t);
    const TrackingSpec &k = s.tracking;
    // tracker -> sf_base through the base, and through the endoscope and the camera pose.
    const RigidTransform via_base = st.tracker_to_base_locator * k.base_locator_to_sf_base;
    const RigidTransform via_cam = st.tracker_to_endoscope_locator * k.endoscope_locator_to_camera *
                                   st.base_to_camera.inverse();
    EXPECT_NEAR(cv::norm(via_base.t - via_cam.t), 0, 1e-9);
    EXPECT_NEAR(cv::norm(via_base.R - via_cam.R), 0, 1e-12);
  }
}

TEST(SceneMotion, QuaternionRoundTrip) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int i = 0; i < 100; ++i) {
    const RigidTransform T =
        RigidTransform::fromQuaternion({1, 2, 3}, U(rng), U(rng), U(rng), U(rng));
    const auto q = T.quaternion();
    const RigidTransform T2 = RigidTransform::fromQuaternion({1, 2, 3}, q[0], q[1], q[2], q[3]);
    EXPECT_NEAR(cv::norm(T.R - T2.R), 0, 1e-12);
  }
}

TEST(PoseStreams, FormatsFollowTheContract) {
  PoseSample s;
  s.name = "endoscope_locator";
  s.parent = "tracker";
  s.time = 1.24;
  s.pose.t = {12.5, -3, 410.2};
  s.seq = 7;
  const std::string j = poseSampleJson(s);
  EXPECT_NE(j.find("\"name\": \"endoscope_locator\""), std::string::npos);
  EXPECT_NE(j.find("\"parent\": \"tracker\""), std::string::npos);
  EXPECT_NE(j.find("\"time\": 1.240000000"), std::string::npos);
  EXPECT_NE(j.find("\"quaternion\": [1.000000000000, 0.000000000000"), std::string::npos);
  EXPECT_EQ(std::string(poseCsvHeader()), "time,name,parent,x,y,z,qw,qx,qy,qz,valid");
  EXPECT_EQ(poseSampleCsv(s).rfind("1.240000000,endoscope_locator,tracker,12.500000,", 0), 0u);
  const std::string tree = treeConfigJson(Scene(), "udp://127.0.0.1:5005", "");
  EXPECT_NE(tree.find("\"source\": \"udp://127.0.0.1:5005\""), std::string::npos);
  EXPECT_NE(tree.find("\"source\": null"), std::string::npos);
  EXPECT_NE(tree.find("\"child\": \"camera\""), std::string::npos);
}

TEST(SceneFile, TheDocumentedExampleSceneLoads) {
  const char *src = std::getenv("SF_SOURCE_DIR");
  if (!src)
    GTEST_SKIP() << "SF_SOURCE_DIR not set";
  const Scene s = loadScene(std::string(src) + "/docs/scenes/example-scene.json");
  EXPECT_TRUE(s.instrument.enabled);
  ASSERT_EQ(s.perturbations.size(), 1u);
  EXPECT_DOUBLE_EQ(s.perturbations[0].amount_mm, 8);
  EXPECT_EQ(s.arm.segments.size(), 2u);
}
