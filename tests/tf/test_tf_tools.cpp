/* Tests of the tf tools: sf-handeye on rendered chessboard images with known tracker poses
 * (checks the recovered camera <- locator link and that it lands in the configuration), and
 * sf-locator-check on good and bad locator definitions (exit status, messages).
 * Usage (from meson): test_tf_tools SF_HANDEYE SF_LOCATOR_CHECK */
#include <gtest/gtest.h>

#include <glib.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <fstream>
#include <random>

#include "common/camera_model.h"
#include "tf/hand_eye.h"

using sf::tf::Pose;

static std::string g_handeye, g_locator_check;

static std::string tmpDir() {
  static std::string dir;
  if (dir.empty()) {
    gchar *d = g_dir_make_tmp("sf-tftools-XXXXXX", nullptr);
    dir = d;
    g_free(d);
  }
  return dir;
}

static Pose rpy(double rx, double ry, double rz, Eigen::Vector3d t) {
  Pose p;
  p.q = Eigen::AngleAxisd(rz * M_PI / 180, Eigen::Vector3d::UnitZ()) *
        Eigen::AngleAxisd(ry * M_PI / 180, Eigen::Vector3d::UnitY()) *
        Eigen::AngleAxisd(rx * M_PI / 180, Eigen::Vector3d::UnitX());
  p.t = t;
  return p;
}

static int run(const std::vector<std::string> &args, std::string *out) {
  std::vector<char *> argv;
  for (const auto &a : args)
    argv.push_back(const_cast<char *>(a.c_str()));
  argv.push_back(nullptr);
  gchar *so = nullptr, *se = nullptr;
  gint status = -1;
  GError *e = nullptr;
  if (!g_spawn_sync(nullptr, argv.data(), nullptr, G_SPAWN_DEFAULT, nullptr, nullptr, &so, &se,
                    &status, &e)) {
    *out = e->message;
    g_error_free(e);
    return -1;
  }
  *out = std::string(so ? so : "") + (se ? se : "");
  g_free(so);
  g_free(se);
  return g_spawn_check_wait_status(status, nullptr) ? 0 : WEXITSTATUS(status);
}

/* Renders a 9x6-square chessboard (8x5 inner corners, 10 mm squares) seen at camera_from_board. */
static cv::Mat renderBoard(const sf::CameraModel &cam, const Pose &cb) {
  const double sq = 10, scale = 4; /* texture px per mm */
  const int margin = 1;            /* squares of white border */
  const int tw = int((9 + 2 * margin) * sq * scale), th = int((6 + 2 * margin) * sq * scale);
  cv::Mat tex(th, tw, CV_8UC1, cv::Scalar(255));
  for (int j = 0; j < 6; ++j)
    for (int i = 0; i < 9; ++i)
      if ((i + j) % 2 == 0)
        cv::rectangle(tex,
                      cv::Rect(int((i + margin) * sq * scale), int((j + margin) * sq * scale),
                               int(sq * scale), int(sq * scale)),
                      cv::Scalar(0), cv::FILLED);
  /* texture px = scale * (X + (margin + 1) * sq): the first inner corner is board (0, 0) */
  const double off = (margin + 1) * sq * scale;
  cv::Matx33d Mtex(scale, 0, off, 0, scale, off, 0, 0, 1);
  const Eigen::Matrix3d R = cb.q.toRotationMatrix();
  cv::Matx33d Rt(R(0, 0), R(0, 1), cb.t.x(), R(1, 0), R(1, 1), cb.t.y(), R(2, 0), R(2, 1),
                 cb.t.z());
  const cv::Matx33d H = cam.K() * Rt * Mtex.inv();
  cv::Mat img;
  cv::warpPerspective(tex, img, cv::Mat(H), cv::Size(cam.width, cam.height), cv::INTER_AREA,
                      cv::BORDER_CONSTANT, cv::Scalar(128));
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.7);
  return img;
}

TEST(HandEyeTool, RecoversLinkFromImages) {
  sf::CameraModel cam;
  cam.valid = true;
  cam.width = 640;
  cam.height = 480;
  cam.fx = cam.fy = 600;
  cam.cx = 319.5;
  cam.cy = 239.5;
  const std::string dir = tmpDir();
  sf::saveCameraModel(cam, dir + "/cam.yaml");
  const Pose X = rpy(5, -8, 30, {4, -12, 140});                  /* locator <- camera */
  const Pose board_in_tracker = rpy(180, 0, 0, {30, -20, 1300}); /* tracker <- board */
  std::ofstream pairs(dir + "/pairs.jsonl");
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  int rendered = 0;
  for (int i = 0; i < 14; ++i) {
    Pose cb = rpy(25 * u(rng), 25 * u(rng), 15 * u(rng), Eigen::Vector3d::Zero());
    const Eigen::Vector3d centre(40, 25, 0);
    cb.t = Eigen::Vector3d(10 * u(rng), 10 * u(rng), 300 + 40 * u(rng)) - cb.q * centre;
    const Pose tracker_from_camera = board_in_tracker * cb.inverse();
    const Pose loc = tracker_from_camera * X.inverse();
    const std::string img = "shot" + std::to_string(i) + ".png";
    ASSERT_TRUE(cv::imwrite(dir + "/" + img, renderBoard(cam, cb)));
    /* the library's own board pose on the rendered image agrees with the truth */
    Pose est;
    double rms = 0;
    std::string why;
    ASSERT_TRUE(sf::tf::chessboardPose(cv::imread(dir + "/" + img, cv::IMREAD_GRAYSCALE),
                                       cv::Size(8, 5), 10, cam, &est, &rms, &why))
        << why << " " << img;
    EXPECT_LT((est.t - cb.t).norm(), 1.0) << img;
    EXPECT_LT(rms, 0.5);
    ++rendered;
    char line[512];
    std::snprintf(line, sizeof line,
                  "{\"locator\": {\"position\": [%.6f, %.6f, %.6f], \"quaternion\": [%.9f, %.9f, "
                  "%.9f, %.9f]}, "
                  "\"image\": \"%s\"}\n",
                  loc.t.x(), loc.t.y(), loc.t.z(), loc.q.w(), loc.q.x(), loc.q.y(), loc.q.z(),
                  img.c_str());
    pairs << line;
  }
  pairs << "{\"locator\": {\"position\": [1, 2], \"quaternion\": [1, 0, 0, 0]}, \"image\": "
           "\"x.png\"}\n";
  pairs.close();
  std::ofstream(dir + "/tree.json")
      << "{\"frames\": [\"tracker\", \"endoscope_locator\", \"camera\"],"
         " \"moving\": [{\"parent\": \"tracker\", \"child\": "
         "\"endoscope_locator\"}]}";
  std::string out;
  const int rc =
      run({g_handeye, "--pairs", dir + "/pairs.jsonl", "--calibration", dir + "/cam.yaml",
           "--pattern", "8x5", "--square", "10", "--config", dir + "/tree.json"},
          &out);
  std::printf("%s", out.c_str());
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("14 pairs (1 skipped)"), std::string::npos);
  for (const char *m : {"tsai", "park", "horaud", "andreff", "daniilidis"})
    EXPECT_NE(out.find(std::string("| ") + m + " |"), std::string::npos) << m;
  /* read back the written static link */
  gchar *text = nullptr;
  ASSERT_TRUE(g_file_get_contents((dir + "/tree.json").c_str(), &text, nullptr, nullptr));
  const std::string json = text;
  g_free(text);
  EXPECT_NE(json.find("\"moving\""), std::string::npos); /* the rest is kept */
  const size_t p = json.find("\"position\"");
  ASSERT_NE(p, std::string::npos);
  double v[7];
  const char *s = json.c_str() + json.find('[', p) + 1;
  char *end = nullptr;
  for (int k = 0; k < 3; ++k) {
    v[k] = g_ascii_strtod(s, &end);
    s = end + 1;
  }
  s = json.c_str() + json.find('[', json.find("\"quaternion\"")) + 1;
  for (int k = 3; k < 7; ++k) {
    v[k] = g_ascii_strtod(s, &end);
    s = end + 1;
  }
  Pose got;
  got.t = Eigen::Vector3d(v[0], v[1], v[2]);
  got.q = Eigen::Quaterniond(v[3], v[4], v[5], v[6]).normalized();
  const double dt = (got.t - X.t).norm(), dr = sf::tf::rotationAngleDeg(got.q, X.q);
  std::printf(
      "hand-eye from %d rendered images: translation error %.3f mm, rotation error %.3f deg\n",
      rendered, dt, dr);
  EXPECT_LT(dt, 2.0);
  EXPECT_LT(dr, 0.5);
  /* bad input: too few pairs */
  std::ofstream(dir + "/two.jsonl")
      << "{\"locator\": {\"position\": [0,0,0], \"quaternion\": [1,0,0,0]}, "
         "\"board\": {\"position\": [0,0,300], \"quaternion\": [1,0,0,0]}}\n";
  EXPECT_EQ(run({g_handeye, "--pairs", dir + "/two.jsonl"}, &out), 1) << out;
  EXPECT_NE(out.find("at least 3"), std::string::npos) << out;
  EXPECT_NE(run({g_handeye, "--pairs", dir + "/missing.jsonl"}, &out), 0);
}

TEST(LocatorCheckTool, ExitStatusAndMessages) {
  const std::string dir = tmpDir();
  std::string out;
  std::ofstream(dir + "/good.json")
      << "{\"name\": \"endo\", \"marker_diameter_mm\": 10, \"markers\": "
         "[[0,0,0],[60,0,0],[0,50,0],[25,20,40]]}";
  EXPECT_EQ(run({g_locator_check, dir + "/good.json"}, &out), 0) << out;
  EXPECT_NE(out.find("meets every requirement"), std::string::npos) << out;
  std::ofstream(dir + "/bad.json") << "{\"locators\": [{\"name\": \"base\", \"markers\": "
                                      "[[0,0,0],[12,0,0],[40,0,0]]}]}";
  EXPECT_EQ(run({g_locator_check, dir + "/bad.json"}, &out), 1) << out;
  EXPECT_NE(out.find("straight line"), std::string::npos) << out;
  EXPECT_NE(out.find("20 mm"), std::string::npos) << out;
  std::ofstream(dir + "/junk.json") << "{\"locators\": 5}";
  EXPECT_EQ(run({g_locator_check, dir + "/junk.json"}, &out), 2) << out;
}

int main(int argc, char **argv) {
  ::testing::InitGoogleTest(&argc, argv);
  if (argc < 3) {
    std::fprintf(stderr, "usage: test_tf_tools SF_HANDEYE SF_LOCATOR_CHECK\n");
    return 2;
  }
  g_handeye = argv[1];
  g_locator_check = argv[2];
  return RUN_ALL_TESTS();
}
