#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "sf-tree-config.h"

#include <json-glib/json-glib.h>

#include <cmath>
#include <cstring>

namespace sf {

/* ---------------------------------------------------------------- parsing helpers */

namespace {

struct Ctx {
  std::string where; /* "file: entry" prefix for messages */
  std::string *err;
  bool fail(const std::string &m) {
    *err = where + m;
    return false;
  }
};

bool getString(JsonObject *o, const char *key, std::string *out, bool required, Ctx &c,
               const std::string &entry) {
  JsonNode *n = json_object_get_member(o, key);
  if (!n) {
    if (required)
      return c.fail(entry + ": \"" + key + "\" is missing");
    return true;
  }
  if (!JSON_NODE_HOLDS_VALUE(n) || json_node_get_value_type(n) != G_TYPE_STRING ||
      !*json_node_get_string(n))
    return c.fail(entry + ": \"" + key + "\" must be a non-empty string");
  *out = json_node_get_string(n);
  return true;
}

bool getNumber(JsonObject *o, const char *key, double *out, Ctx &c, const std::string &entry) {
  JsonNode *n = json_object_get_member(o, key);
  if (!n)
    return true;
  if (!JSON_NODE_HOLDS_VALUE(n) ||
      (json_node_get_value_type(n) != G_TYPE_DOUBLE &&
       json_node_get_value_type(n) != G_TYPE_INT64) ||
      !std::isfinite(json_node_get_double(n)))
    return c.fail(entry + ": \"" + key + "\" must be a number");
  *out = json_node_get_double(n);
  return true;
}

bool getNumbers(JsonNode *n, int count, double *out) {
  if (!n || !JSON_NODE_HOLDS_ARRAY(n))
    return false;
  JsonArray *a = json_node_get_array(n);
  if ((int)json_array_get_length(a) != count)
    return false;
  for (int i = 0; i < count; ++i) {
    JsonNode *e = json_array_get_element(a, i);
    if (!JSON_NODE_HOLDS_VALUE(e) || (json_node_get_value_type(e) != G_TYPE_DOUBLE &&
                                      json_node_get_value_type(e) != G_TYPE_INT64))
      return false;
    out[i] = json_node_get_double(e);
  }
  return true;
}

bool getPose(JsonObject *o, tf::Pose *pose, Ctx &c, const std::string &entry) {
  double m[16], p[3] = {0, 0, 0}, q[4];
  std::string why;
  if (JsonNode *mn = json_object_get_member(o, "matrix")) {
    if (!getNumbers(mn, 16, m))
      return c.fail(entry + ": \"matrix\" must be 16 numbers (row-major 4x4)");
    if (!tf::poseFromMatrix(m, pose, &why))
      return c.fail(entry + ": " + why);
    return true;
  }
  if (!getNumbers(json_object_get_member(o, "position"), 3, p))
    return c.fail(entry + ": \"position\" must be 3 numbers (mm)");
  if (!getNumbers(json_object_get_member(o, "quaternion"), 4, q))
    return c.fail(entry + ": \"quaternion\" must be 4 numbers [w, x, y, z]");
  if (!tf::poseFromQuaternion(p, q, pose, &why))
    return c.fail(entry + ": " + why);
  return true;
}

JsonArray *getArray(JsonObject *root, const char *key, bool *bad) {
  JsonNode *n = json_object_get_member(root, key);
  *bad = n && !JSON_NODE_HOLDS_ARRAY(n);
  return n && JSON_NODE_HOLDS_ARRAY(n) ? json_node_get_array(n) : nullptr;
}

} // namespace

bool parseTreeConfig(const std::string &json, const std::string &base_dir, TreeConfig *out,
                     std::string *err) {
  Ctx c{out->path.empty() ? std::string() : out->path + ": ", err};
  JsonParser *parser = json_parser_new_immutable();
  GError *e = nullptr;
  if (!g_utf8_validate(json.data(), json.size(), nullptr) ||
      !json_parser_load_from_data(parser, json.data(), json.size(), &e)) {
    const std::string m = e ? e->message : "not UTF-8 text";
    g_clear_error(&e);
    g_object_unref(parser);
    return c.fail("not valid JSON: " + m);
  }
  JsonNode *rn = json_parser_get_root(parser);
  if (!rn || !JSON_NODE_HOLDS_OBJECT(rn)) {
    g_object_unref(parser);
    return c.fail("the configuration must be a JSON object");
  }
  JsonObject *root = json_node_get_object(rn);
  bool ok = true, bad = false;
  auto done = [&](bool r) {
    g_object_unref(parser);
    return r;
  };

  if (JsonArray *fr = getArray(root, "frames", &bad)) {
    for (guint i = 0; i < json_array_get_length(fr); ++i) {
      JsonNode *n = json_array_get_element(fr, i);
      if (!JSON_NODE_HOLDS_VALUE(n) || json_node_get_value_type(n) != G_TYPE_STRING ||
          !*json_node_get_string(n))
        return done(c.fail("\"frames\" must be a list of non-empty strings"));
      out->frames.push_back(json_node_get_string(n));
    }
  }
  if (bad)
    return done(c.fail("\"frames\" must be a list"));

  JsonArray *st = getArray(root, "static", &bad);
  if (bad)
    return done(c.fail("\"static\" must be a list"));
  for (guint i = 0; st && ok && i < json_array_get_length(st); ++i) {
    const std::string entry = "static entry " + std::to_string(i);
    JsonNode *n = json_array_get_element(st, i);
    if (!JSON_NODE_HOLDS_OBJECT(n))
      return done(c.fail(entry + " is not an object"));
    JsonObject *o = json_node_get_object(n);
    StaticSpec s;
    ok = getString(o, "parent", &s.parent, true, c, entry) &&
         getString(o, "child", &s.child, true, c, entry) && getPose(o, &s.pose, c, entry);
    if (ok)
      out->statics.push_back(s);
  }
  if (!ok)
    return done(false);

  JsonArray *mv = getArray(root, "moving", &bad);
  if (bad)
    return done(c.fail("\"moving\" must be a list"));
  for (guint i = 0; mv && ok && i < json_array_get_length(mv); ++i) {
    const std::string entry = "moving entry " + std::to_string(i);
    JsonNode *n = json_array_get_element(mv, i);
    if (!JSON_NODE_HOLDS_OBJECT(n))
      return done(c.fail(entry + " is not an object"));
    JsonObject *o = json_node_get_object(n);
    MovingSpec m;
    std::string stamp = "auto";
    double latency_ms = 0, offset_ms = 0;
    ok = getString(o, "parent", &m.parent, true, c, entry) &&
         getString(o, "child", &m.child, true, c, entry) &&
         getString(o, "source", &m.source, false, c, entry) &&
         getString(o, "device", &m.device, false, c, entry) &&
         getString(o, "stamp", &stamp, false, c, entry) &&
         getNumber(o, "latency_ms", &latency_ms, c, entry) &&
         getNumber(o, "clock_offset_ms", &offset_ms, c, entry);
    if (!ok)
      break;
    if (!stampModeFromString(stamp, &m.options.stamp))
      return done(c.fail(entry + ": \"stamp\" must be auto, arrival, sender or sender-unix"));
    if (std::abs(latency_ms) > 10000 || std::abs(offset_ms) > 1e12)
      return done(c.fail(entry + ": latency_ms must be within +-10000"));
    if (m.device.empty())
      m.device = m.child;
    m.latency_ns = (gint64)std::llround(latency_ms * 1e6);
    m.options.clock_offset_ns = (gint64)std::llround(offset_ms * 1e6);
    m.options.base_dir = base_dir;
    out->movings.push_back(m);
  }
  if (!ok)
    return done(false);

  if (JsonNode *vn = json_object_get_member(root, "measurement_volume")) {
    if (!JSON_NODE_HOLDS_OBJECT(vn))
      return done(c.fail("\"measurement_volume\" must be an object"));
    JsonObject *v = json_node_get_object(vn);
    std::string type = "box";
    if (!getString(v, "type", &type, false, c, "measurement_volume") ||
        !getString(v, "frame", &out->volume_frame, false, c, "measurement_volume"))
      return done(false);
    if (type != "box")
      return done(c.fail("measurement_volume: only \"type\": \"box\" is supported"));
    double mn[3], mx[3];
    if (!getNumbers(json_object_get_member(v, "min"), 3, mn) ||
        !getNumbers(json_object_get_member(v, "max"), 3, mx))
      return done(c.fail("measurement_volume: \"min\" and \"max\" must be 3 numbers (mm)"));
    out->volume_min = Eigen::Vector3d(mn[0], mn[1], mn[2]);
    out->volume_max = Eigen::Vector3d(mx[0], mx[1], mx[2]);
    out->has_volume = true;
  }

  JsonArray *lo = getArray(root, "locators", &bad);
  if (bad)
    return done(c.fail("\"locators\" must be a list"));
  for (guint i = 0; lo && i < json_array_get_length(lo); ++i) {
    const std::string entry = "locator " + std::to_string(i);
    JsonNode *n = json_array_get_element(lo, i);
    if (!JSON_NODE_HOLDS_OBJECT(n))
      return done(c.fail(entry + " is not an object"));
    JsonObject *o = json_node_get_object(n);
    tf::LocatorDefinition d;
    if (!getString(o, "name", &d.name, true, c, entry) ||
        !getNumber(o, "marker_diameter_mm", &d.marker_diameter_mm, c, entry))
      return done(false);
    JsonNode *mk = json_object_get_member(o, "markers");
    if (!mk || !JSON_NODE_HOLDS_ARRAY(mk))
      return done(c.fail(entry + ": \"markers\" must be a list of [x, y, z]"));
    JsonArray *ma = json_node_get_array(mk);
    for (guint k = 0; k < json_array_get_length(ma); ++k) {
      double p[3];
      if (!getNumbers(json_array_get_element(ma, k), 3, p))
        return done(c.fail(entry + ": \"markers\" must be a list of [x, y, z]"));
      d.markers.emplace_back(p[0], p[1], p[2]);
    }
    out->locators.push_back(d);
  }
  return done(true);
}

bool loadTreeConfig(const std::string &path, TreeConfig *out, std::string *err) {
  gchar *contents = nullptr;
  gsize len = 0;
  GError *e = nullptr;
  if (!g_file_get_contents(path.c_str(), &contents, &len, &e)) {
    *err = "cannot read the transformation tree configuration \"" + path +
           "\": " + (e ? e->message : "?");
    g_clear_error(&e);
    return false;
  }
  std::string json(contents, len);
  g_free(contents);
  gchar *dir = g_path_get_dirname(path.c_str());
  out->path = path;
  const bool ok = parseTreeConfig(json, dir, out, err);
  g_free(dir);
  return ok;
}

static JsonNode *numbersNode(const double *v, int n) {
  JsonArray *a = json_array_sized_new(n);
  for (int i = 0; i < n; ++i)
    json_array_add_double_element(a, v[i]);
  JsonNode *node = json_node_new(JSON_NODE_ARRAY);
  json_node_take_array(node, a);
  return node;
}

bool writeStaticTransform(const std::string &path, const std::string &parent,
                          const std::string &child, const tf::Pose &pose, std::string *err) {
  JsonParser *parser = json_parser_new();
  GError *e = nullptr;
  JsonNode *root = nullptr;
  if (g_file_test(path.c_str(), G_FILE_TEST_EXISTS)) {
    if (!json_parser_load_from_file(parser, path.c_str(), &e)) {
      *err = path + ": " + (e ? e->message : "?");
      g_clear_error(&e);
      g_object_unref(parser);
      return false;
    }
    root = json_node_copy(json_parser_get_root(parser));
  }
  g_object_unref(parser);
  if (!root || !JSON_NODE_HOLDS_OBJECT(root)) {
    if (root)
      json_node_unref(root);
    root = json_node_new(JSON_NODE_OBJECT);
    json_node_take_object(root, json_object_new());
  }
  JsonObject *o = json_node_get_object(root);
  if (!json_object_has_member(o, "static") ||
      !JSON_NODE_HOLDS_ARRAY(json_object_get_member(o, "static")))
    json_object_set_array_member(o, "static", json_array_new());
  JsonArray *st = json_object_get_array_member(o, "static");
  JsonObject *entry = json_object_new();
  json_object_set_string_member(entry, "parent", parent.c_str());
  json_object_set_string_member(entry, "child", child.c_str());
  const double p[3] = {pose.t[0], pose.t[1], pose.t[2]};
  const double q[4] = {pose.q.w(), pose.q.x(), pose.q.y(), pose.q.z()};
  json_object_set_member(entry, "position", numbersNode(p, 3));
  json_object_set_member(entry, "quaternion", numbersNode(q, 4));
  bool replaced = false;
  for (guint i = 0; i < json_array_get_length(st); ++i) {
    JsonNode *n = json_array_get_element(st, i);
    if (!JSON_NODE_HOLDS_OBJECT(n))
      continue;
    JsonObject *x = json_node_get_object(n);
    const char *pp = json_object_get_string_member_with_default(x, "parent", "");
    const char *cc = json_object_get_string_member_with_default(x, "child", "");
    if (parent == pp && child == cc) {
      json_node_take_object(n, entry);
      replaced = true;
      break;
    }
  }
  if (!replaced)
    json_array_add_object_element(st, entry);
  JsonGenerator *gen = json_generator_new();
  json_generator_set_pretty(gen, TRUE);
  json_generator_set_root(gen, root);
  const bool ok = json_generator_to_file(gen, path.c_str(), &e);
  if (!ok) {
    *err = path + ": " + (e ? e->message : "?");
    g_clear_error(&e);
  }
  g_object_unref(gen);
  json_node_unref(root);
  return ok;
}

/* ---------------------------------------------------------------- TreeInputs */

bool TreeInputs::open(const TreeConfig &cfg, gint64 buffer_length_ns,
                      std::vector<std::string> *warnings, std::string *err) {
  const std::string where = cfg.path.empty() ? std::string() : cfg.path + ": ";
  tree_ = std::make_unique<tf::TransformTree>(buffer_length_ns);
  try {
    for (const auto &f : cfg.frames)
      tree_->addFrame(f);
    tree_->restrictFrames(!cfg.frames.empty());
    for (const auto &s : cfg.statics)
      tree_->addStatic(s.parent, s.child, s.pose);
    for (const auto &m : cfg.movings)
      tree_->addMoving(m.parent, m.child, m.latency_ns);
    if (cfg.has_volume)
      tree_->setMeasurementVolume(cfg.volume_frame, cfg.volume_min, cfg.volume_max);
  } catch (const std::exception &e) {
    *err = where + e.what();
    return false;
  }
  bool locator_error = false;
  for (const auto &l : cfg.locators)
    for (const auto &issue : tf::checkLocatorGeometry(l)) {
      warnings->push_back((issue.error ? "error: " : "warning: ") + issue.message);
      locator_error |= issue.error;
    }
  if (locator_error) {
    *err = where + "a locator definition violates the minimum requirements of the design "
                   "(Table 8.1)";
    return false;
  }
  sources_.clear();
  routes_.clear();
  all_routes_.clear();
  std::unordered_map<std::string, size_t> by_uri;
  for (const auto &m : cfg.movings) {
    const int link = tree_->movingLinkForChild(m.child);
    const Route r{link, m.parent};
    if (all_routes_.count(m.device)) {
      *err = where + "two moving links take samples named \"" + m.device + "\"";
      return false;
    }
    all_routes_[m.device] = r;
    if (m.source.empty())
      continue; /* pushed by the application */
    auto it = by_uri.find(m.source);
    if (it == by_uri.end()) {
      auto src = PoseSource::create(m.source, m.options, err);
      if (!src) {
        *err = where + *err;
        return false;
      }
      by_uri[m.source] = sources_.size();
      sources_.push_back(std::move(src));
      routes_.emplace_back();
      it = by_uri.find(m.source);
    }
    routes_[it->second][m.device] = r;
  }
  return true;
}

bool TreeInputs::route(const std::unordered_map<std::string, Route> &table, const tf::PoseSample &s,
                       gint64 stamp_ns, std::string *why) {
  auto it = table.find(s.name);
  if (it == table.end()) {
    unmatched_++;
    *why = "no moving link takes samples named \"" + s.name + "\"";
    return false;
  }
  const Route &r = it->second;
  if (!s.parent.empty() && s.parent != r.parent) {
    *why = "sample \"" + s.name + "\" is expressed in \"" + s.parent +
           "\", the link's parent is \"" + r.parent + "\"";
    tree_->countRejected(r.link, *why);
    return false;
  }
  tf::Pose p;
  if (!tf::samplePose(s, &p, why)) {
    tree_->countRejected(r.link, *why);
    return false;
  }
  if (!tree_->insert(r.link, stamp_ns, p, s.valid)) {
    *why = "rejected by the link buffer (too old or invalid)";
    return false;
  }
  return true;
}

bool TreeInputs::start(ClockFn clock, std::string *err) {
  for (size_t i = 0; i < sources_.size(); ++i) {
    const auto *table = &routes_[i];
    auto cb = [this, table](const tf::PoseSample &s, gint64 stamp) {
      std::string why;
      route(*table, s, stamp, &why);
    };
    if (!sources_[i]->start(cb, clock, err)) {
      for (size_t k = 0; k < i; ++k)
        sources_[k]->stop();
      return false;
    }
  }
  started_ = true;
  return true;
}

void TreeInputs::stop() {
  for (auto &s : sources_)
    s->stop();
  started_ = false;
}

void TreeInputs::poll(gint64 t) {
  for (auto &s : sources_)
    s->poll(t);
}

bool TreeInputs::push(const tf::PoseSample &s, gint64 stamp_ns, std::string *why) {
  if (!tree_) {
    *why = "no transformation tree is loaded";
    return false;
  }
  return route(all_routes_, s, stamp_ns, why);
}

} // namespace sf
