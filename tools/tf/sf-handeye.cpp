/* sf-handeye: hand-eye calibration of the tracked endoscope (camera <- endoscope locator).
 *
 *   sf-handeye --pairs pairs.jsonl [--calibration endo.yaml --pattern 9x6 --square 10]
 *              [--method auto|tsai|park|horaud|andreff|daniilidis] [--config tree.json]
 *
 * pairs.jsonl: one recorded pair per line, the tracker's pose of the endoscope locator and
 * either the chessboard image seen at that moment or the board's pose in the camera:
 *   {"locator": {"position": [x,y,z], "quaternion": [w,x,y,z]}, "image": "shot01.png"}
 *   {"locator": {...}, "board": {"position": [...], "quaternion": [...]}}
 * Image paths are relative to the pairs file. Runs every cv::calibrateHandEye method, prints
 * the residuals of each (the spread of the fixed board in the tracker frame) and writes the
 * chosen one (default: smallest translation residual) as the static link
 * endoscope_locator -> camera into --config. */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <json-glib/json-glib.h>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

#include "sf-tree-config.h"
#include "tf/hand_eye.h"

static bool readPose(JsonObject *o, const char *key, sf::tf::Pose *p, std::string *why) {
  JsonNode *n = json_object_get_member(o, key);
  if (!n || !JSON_NODE_HOLDS_OBJECT(n)) {
    *why = std::string("\"") + key + "\" must be an object with position and quaternion";
    return false;
  }
  JsonObject *po = json_node_get_object(n);
  double pos[3], q[4];
  auto nums = [&](const char *k, int cnt, double *out) {
    JsonNode *a = json_object_get_member(po, k);
    if (!a || !JSON_NODE_HOLDS_ARRAY(a) ||
        (int)json_array_get_length(json_node_get_array(a)) != cnt)
      return false;
    for (int i = 0; i < cnt; ++i) {
      JsonNode *e = json_array_get_element(json_node_get_array(a), i);
      if (!JSON_NODE_HOLDS_VALUE(e) || (json_node_get_value_type(e) != G_TYPE_DOUBLE &&
                                        json_node_get_value_type(e) != G_TYPE_INT64))
        return false;
      out[i] = json_node_get_double(e);
    }
    return true;
  };
  if (!nums("position", 3, pos) || !nums("quaternion", 4, q)) {
    *why = std::string("\"") + key + "\" needs \"position\" (3 numbers) and \"quaternion\" (4)";
    return false;
  }
  return sf::tf::poseFromQuaternion(pos, q, p, why);
}

static void usage() {
  std::fprintf(stderr, "usage: sf-handeye --pairs FILE [--calibration CAM.yaml --pattern COLSxROWS "
                       "--square MM] [--method auto|tsai|park|horaud|andreff|daniilidis] "
                       "[--config TREE.json]\n");
}

int main(int argc, char **argv) {
  std::string pairs_path, calib, method = "auto", config;
  cv::Size pattern(9, 6);
  double square = 10.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        usage();
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--pairs")
      pairs_path = next();
    else if (a == "--calibration")
      calib = next();
    else if (a == "--pattern") {
      const std::string p = next();
      if (std::sscanf(p.c_str(), "%dx%d", &pattern.width, &pattern.height) != 2 ||
          pattern.width < 2 || pattern.height < 2) {
        std::fprintf(stderr, "sf-handeye: --pattern must be COLSxROWS inner corners, e.g. 9x6\n");
        return 2;
      }
    } else if (a == "--square")
      square = std::atof(next().c_str());
    else if (a == "--method")
      method = next();
    else if (a == "--config")
      config = next();
    else {
      usage();
      return 2;
    }
  }
  if (pairs_path.empty() || !(square > 0)) {
    usage();
    return 2;
  }
  sf::CameraModel cam;
  if (!calib.empty()) {
    try {
      cam = sf::loadCameraModel(calib);
    } catch (const std::exception &e) {
      std::fprintf(stderr, "sf-handeye: %s\n", e.what());
      return 1;
    }
  }
  std::ifstream in(pairs_path);
  if (!in) {
    std::fprintf(stderr, "sf-handeye: cannot read %s\n", pairs_path.c_str());
    return 1;
  }
  gchar *dir = g_path_get_dirname(pairs_path.c_str());
  const std::string base_dir = dir;
  g_free(dir);
  std::vector<sf::tf::HandEyePair> pairs;
  std::string line;
  int line_no = 0, skipped = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#')
      continue;
    JsonParser *parser = json_parser_new();
    std::string why;
    sf::tf::HandEyePair pair;
    bool ok = json_parser_load_from_data(parser, line.c_str(), -1, NULL) &&
              JSON_NODE_HOLDS_OBJECT(json_parser_get_root(parser));
    if (!ok)
      why = "not a JSON object";
    JsonObject *o = ok ? json_node_get_object(json_parser_get_root(parser)) : NULL;
    ok = ok && readPose(o, "locator", &pair.tracker_from_locator, &why);
    if (ok && json_object_has_member(o, "board")) {
      ok = readPose(o, "board", &pair.camera_from_board, &why);
    } else if (ok && json_object_has_member(o, "image")) {
      std::string img = json_object_get_string_member_with_default(o, "image", "");
      if (!g_path_is_absolute(img.c_str()))
        img = base_dir + "/" + img;
      if (!cam.valid) {
        why = "images need --calibration";
        ok = false;
      } else {
        const cv::Mat m = cv::imread(img, cv::IMREAD_GRAYSCALE);
        double rms = 0;
        ok = !m.empty() &&
             sf::tf::chessboardPose(m, pattern, square, cam, &pair.camera_from_board, &rms, &why);
        if (m.empty())
          why = "cannot read image " + img;
        if (ok)
          std::printf("%s: board at %.1f mm, reprojection %.3f px\n", img.c_str(),
                      pair.camera_from_board.t.norm(), rms);
      }
    } else if (ok) {
      why = "needs \"board\" or \"image\"";
      ok = false;
    }
    g_object_unref(parser);
    if (!ok) {
      std::fprintf(stderr, "%s:%d: skipped: %s\n", pairs_path.c_str(), line_no, why.c_str());
      ++skipped;
      continue;
    }
    pairs.push_back(pair);
  }
  std::printf("%zu pairs (%d skipped)\n", pairs.size(), skipped);
  const auto results = sf::tf::calibrateHandEyeAll(pairs);
  std::printf("| method | board spread RMS (mm) | board spread RMS (deg) | locator <- camera "
              "translation (mm) |\n|---|---:|---:|---|\n");
  const sf::tf::HandEyeResult *best = NULL;
  for (const auto &r : results) {
    if (!r.ok) {
      std::printf("| %s | failed: %s | | |\n", r.method.c_str(), r.error.c_str());
      continue;
    }
    std::printf("| %s | %.4f | %.4f | %.3f %.3f %.3f |\n", r.method.c_str(), r.rms_translation_mm,
                r.rms_rotation_deg, r.locator_from_camera.t.x(), r.locator_from_camera.t.y(),
                r.locator_from_camera.t.z());
    if (method == "auto" ? (!best || r.rms_translation_mm < best->rms_translation_mm)
                         : r.method == method)
      best = &r;
  }
  if (!best) {
    std::fprintf(stderr,
                 "sf-handeye: no usable result (method %s); need >= 3 pairs with "
                 "rotations about non-parallel axes\n",
                 method.c_str());
    return 1;
  }
  const auto &q = best->locator_from_camera.q;
  std::printf(
      "chosen: %s\n{\"parent\": \"endoscope_locator\", \"child\": \"camera\", \"position\": "
      "[%.6f, %.6f, %.6f], \"quaternion\": [%.9f, %.9f, %.9f, %.9f]}\n",
      best->method.c_str(), best->locator_from_camera.t.x(), best->locator_from_camera.t.y(),
      best->locator_from_camera.t.z(), q.w(), q.x(), q.y(), q.z());
  if (!config.empty()) {
    std::string err;
    if (!sf::writeStaticTransform(config, "endoscope_locator", "camera", best->locator_from_camera,
                                  &err)) {
      std::fprintf(stderr, "sf-handeye: %s\n", err.c_str());
      return 1;
    }
    std::printf("written to %s\n", config.c_str());
  }
  return 0;
}
