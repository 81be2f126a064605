/* The transformation-tree configuration file (JSON, docs/pose-streams.md, extended in
 * docs/framexform.md) and the glue that builds a tf::TransformTree from it and feeds its moving
 * links from pose sources. Shared by framexform, the tools and (for its own sources)
 * deviationsink. */
#pragma once

#include "sf-pose-source.h"

#include "tf/locator_geometry.h"
#include "tf/transform_tree.h"

#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

namespace sf {

struct StaticSpec {
  std::string parent, child;
  tf::Pose pose;
};

struct MovingSpec {
  std::string parent, child;
  std::string source;    /* igtl://, udp://, file:// or empty (pushed by the application) */
  std::string device;    /* sample name / OpenIGTLink device or tool name (default: child) */
  gint64 latency_ns = 0; /* the sample describes the scene this long before its stamp */
  SourceOptions options; /* stamp mode and clock offset of its source */
};

struct TreeConfig {
  std::string path; /* where it was loaded from (for messages), may be empty */
  std::vector<std::string> frames;
  std::vector<StaticSpec> statics;
  std::vector<MovingSpec> movings;
  bool has_volume = false;
  std::string volume_frame = "tracker";
  Eigen::Vector3d volume_min, volume_max;
  std::vector<tf::LocatorDefinition> locators;
};

/* Parse errors name the file and the entry; they are meant for GST_ELEMENT_ERROR. */
bool parseTreeConfig(const std::string &json, const std::string &base_dir, TreeConfig *out,
                     std::string *err);
bool loadTreeConfig(const std::string &path, TreeConfig *out, std::string *err);
/* Adds or replaces the static link parent -> child in the configuration file at path. */
bool writeStaticTransform(const std::string &path, const std::string &parent,
                          const std::string &child, const tf::Pose &pose, std::string *err);

/* A tree built from a configuration plus the pose sources driving its moving links. */
class TreeInputs {
public:
  TreeInputs() = default;
  ~TreeInputs() { stop(); }

  /* Builds the tree (rejecting unknown frames, cycles, second parents) and creates the sources;
   * locator-geometry findings are appended to *warnings (errors make it fail). */
  bool open(const TreeConfig &cfg, gint64 buffer_length_ns, std::vector<std::string> *warnings,
            std::string *err);
  bool start(ClockFn clock, std::string *err);
  void stop();
  /* Lets file sources deliver everything up to t (+ their look-ahead). */
  void poll(gint64 t_ns);
  /* Application push: routed by sample name to the moving link with that device/child name. */
  bool push(const tf::PoseSample &s, gint64 stamp_ns, std::string *why);

  tf::TransformTree &tree() { return *tree_; }
  const std::vector<std::unique_ptr<PoseSource>> &sources() const { return sources_; }
  guint64 unmatched() const { return unmatched_.load(); }

private:
  struct Route {
    int link;
    std::string parent;
  };
  bool route(const std::unordered_map<std::string, Route> &table, const tf::PoseSample &s,
             gint64 stamp_ns, std::string *why);

  std::unique_ptr<tf::TransformTree> tree_;
  std::vector<std::unique_ptr<PoseSource>> sources_;
  std::vector<std::unordered_map<std::string, Route>> routes_; /* per source */
  std::unordered_map<std::string, Route> all_routes_;          /* for push() */
  std::atomic<guint64> unmatched_{0};
  bool started_ = false;
};

} // namespace sf
