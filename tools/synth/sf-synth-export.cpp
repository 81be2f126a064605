/* sf-synth-export: writes a dataset of synthetic STIFF-FLOP frames with exact truth.
 *
 *   sf-synth-export --output DIR [--frames N] [--width W --height H] [--scene FILE]
 *                   [--seed S] [--randomize [--scene-frames K]] [--fps F] [--no-diffuse]
 *
 * DIR/frames/NNNNNN.png   rendered frames (8-bit RGB PNG)
 * DIR/masks/NNNNNN.png    arm masks (255 = arm)
 * DIR/diffuse/NNNNNN.png  specular-free, noise-free renderings
 * DIR/truth.jsonl         one truth object per frame, the schema of metajson
 * DIR/tracker.jsonl       tracker side stream; DIR/control.jsonl control-model side stream
 * DIR/tree.json           transformation tree (framexform configuration)
 * DIR/scenes/NNNN.json    the scene (or each randomised scene) as a scene file
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>

#include <glib.h>
#include <glib/gstdio.h>
#include <gst/gst.h>
#include <gst/stiffflop/stiffflop.h>
#include <opencv2/imgcodecs.hpp>

#include "armsynthsrc-truth.h"
#include "synth/pose_streams.h"
#include "synth/random_scene.h"
#include "synth/scene.h"
#include "synth/scene_renderer.h"

static void progress(guint64 done, guint64 total, double fps) {
  const int W = 40;
  const int filled = total ? (int)(W * done / total) : W;
  std::string bar(filled, '#');
  bar.resize(W, ' ');
  std::fprintf(stderr, "\r[%s] %llu/%llu frames  %.1f fps", bar.c_str(), (unsigned long long)done,
               (unsigned long long)total, fps);
  std::fflush(stderr);
}

static bool write_text(const std::string &path, const std::string &text) {
  std::ofstream o(path, std::ios::trunc);
  o << text;
  return (bool)o;
}

int main(int argc, char **argv) {
  gchar *output = NULL, *scene_path = NULL;
  gint frames = 20, width = 1280, height = 720, scene_frames = 50;
  gint64 seed = -1;
  gdouble fps = 50.0;
  gboolean randomize = FALSE, no_diffuse = FALSE, no_progress = FALSE;
  GOptionEntry entries[] = {
      {"output", 'o', 0, G_OPTION_ARG_FILENAME, &output, "Output directory (created)", "DIR"},
      {"frames", 'n', 0, G_OPTION_ARG_INT, &frames, "Number of frames (default 20)", "N"},
      {"width", 'W', 0, G_OPTION_ARG_INT, &width, "Frame width (default 1280)", "W"},
      {"height", 'H', 0, G_OPTION_ARG_INT, &height, "Frame height (default 720)", "H"},
      {"scene", 's', 0, G_OPTION_ARG_FILENAME, &scene_path, "Scene file (default scene if absent)",
       "FILE"},
      {"seed", 0, 0, G_OPTION_ARG_INT64, &seed, "Seed (overrides the scene's)", "S"},
      {"randomize", 'r', 0, G_OPTION_ARG_NONE, &randomize,
       "Randomise the scene (shape, textures, lighting, pose) every --scene-frames frames", NULL},
      {"scene-frames", 0, 0, G_OPTION_ARG_INT, &scene_frames,
       "Frames per randomised scene (default 50)", "K"},
      {"fps", 0, 0, G_OPTION_ARG_DOUBLE, &fps, "Frame rate of the scene time (default 50)", "F"},
      {"no-diffuse", 0, 0, G_OPTION_ARG_NONE, &no_diffuse, "Do not write diffuse images", NULL},
      {"no-progress", 0, 0, G_OPTION_ARG_NONE, &no_progress, "No progress bar", NULL},
      {NULL, 0, 0, G_OPTION_ARG_NONE, NULL, NULL, NULL},
  };
  GError *err = NULL;
  GOptionContext *ctx = g_option_context_new("- write a synthetic STIFF-FLOP dataset");
  g_option_context_add_main_entries(ctx, entries, NULL);
  g_option_context_set_description(
      ctx,
      "Writes frames/, masks/, diffuse/ (PNG), truth.jsonl (the metajson schema), tracker.jsonl, "
      "control.jsonl, tree.json and scenes/ into the output directory.");
  if (!g_option_context_parse(ctx, &argc, &argv, &err)) {
    std::fprintf(stderr, "sf-synth-export: %s\n", err->message);
    return 2;
  }
  g_option_context_free(ctx);
  if (!output || frames < 1 || width < 1 || height < 1 || scene_frames < 1 || !(fps > 0)) {
    std::fprintf(stderr, "sf-synth-export: --output DIR is required; --frames, --width, "
                         "--height, --scene-frames and --fps must be positive (see --help)\n");
    return 2;
  }
  gst_init(NULL, NULL);

  sf::synth::Scene base;
  try {
    if (scene_path)
      base = sf::synth::loadScene(scene_path);
  } catch (const std::exception &e) {
    std::fprintf(stderr, "sf-synth-export: %s\n", e.what());
    return 1;
  }
  if (seed >= 0)
    base.seed = (uint64_t)seed;

  const std::string dir = output;
  for (const char *sub : {"", "/frames", "/masks", "/diffuse", "/scenes"}) {
    if (no_diffuse && std::string(sub) == "/diffuse")
      continue;
    if (g_mkdir_with_parents((dir + sub).c_str(), 0755) != 0) {
      std::fprintf(stderr, "sf-synth-export: cannot create %s%s\n", dir.c_str(), sub);
      return 1;
    }
  }
  std::ofstream truth_out(dir + "/truth.jsonl", std::ios::trunc);
  sf::synth::PoseFileWriter tracker, control;
  try {
    tracker.open(dir + "/tracker.jsonl");
    control.open(dir + "/control.jsonl");
  } catch (const std::exception &e) {
    std::fprintf(stderr, "sf-synth-export: %s\n", e.what());
    return 1;
  }
  gchar *abs = g_canonicalize_filename((dir + "/tracker.jsonl").c_str(), NULL);
  gchar *uri = g_filename_to_uri(abs, NULL, NULL);
  write_text(dir + "/tree.json", sf::synth::treeConfigJson(base, uri, uri));
  g_free(uri);
  g_free(abs);

  sf::synth::SceneRenderer renderer;
  sf::synth::RenderedFrame f;
  sf::synth::RenderOptions opt;
  opt.diffuse = !no_diffuse;
  opt.frame_duration_s = 1.0 / fps;
  const auto t0 = std::chrono::steady_clock::now();
  int scene_index = -1;
  for (gint i = 0; i < frames; ++i) {
    const int want_scene = randomize ? i / scene_frames : 0;
    if (want_scene != scene_index) {
      scene_index = want_scene;
      try {
        const sf::synth::Scene s =
            randomize ? sf::synth::randomScene(base.seed * 1000003ull + (uint64_t)scene_index, base)
                      : base;
        renderer.configure(s, width, height);
        char name[64];
        std::snprintf(name, sizeof name, "/scenes/%04d.json", scene_index);
        write_text(dir + name, sf::synth::sceneToJson(s));
      } catch (const std::exception &e) {
        std::fprintf(stderr, "\nsf-synth-export: %s\n", e.what());
        return 1;
      }
    }
    const double t = i / fps;
    try {
      renderer.render((uint64_t)i, t, f, opt);
    } catch (const std::exception &e) {
      std::fprintf(stderr, "\nsf-synth-export: frame %d: %s\n", i, e.what());
      return 1;
    }
    char name[64];
    std::snprintf(name, sizeof name, "%06d.png", i);
    bool ok =
        cv::imwrite(dir + "/frames/" + name, f.bgr) && cv::imwrite(dir + "/masks/" + name, f.mask);
    if (opt.diffuse)
      ok = ok && cv::imwrite(dir + "/diffuse/" + name, f.diffuse);

    GstBuffer *buf = gst_buffer_new();
    GstSfTruthMeta *m = gst_buffer_add_sf_truth_meta(buf, width, height);
    sf::synth::fillTruthMeta(m, f.truth);
    const GstClockTime rt = (GstClockTime)(t * GST_SECOND + 0.5);
    GST_BUFFER_PTS(buf) = rt;
    GST_BUFFER_DURATION(buf) = (GstClockTime)(GST_SECOND / fps + 0.5);
    gchar *json = gst_sf_buffer_to_json(buf, i, rt);
    truth_out << json << "\n";
    g_free(json);
    gst_buffer_unref(buf);
    tracker.write(sf::synth::trackerSamples(f.truth, t, i));
    control.write(sf::synth::controlSamples(f.truth, t, i));
    if (!ok || !truth_out || !tracker.good() || !control.good()) {
      std::fprintf(stderr, "\nsf-synth-export: writing frame %d into %s failed\n", i, dir.c_str());
      return 1;
    }
    if (!no_progress) {
      const double el =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      progress((guint64)i + 1, (guint64)frames, el > 0 ? (i + 1) / el : 0.0);
    }
  }
  if (!no_progress)
    std::fprintf(stderr, "\n");
  std::printf("wrote %d frames to %s\n", frames, dir.c_str());
  g_free(output);
  g_free(scene_path);
  return 0;
}
