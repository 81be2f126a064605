// Benchmark of the synthetic scene renderer (armsynthsrc / sf-synth-export): time per frame on
// one core for the default scene and variants, against a baseline measured in the same run
// (filling a frame and converting it to BGRx, the least any video source does).
// CPU time of this thread is reported next to wall time: the build machine is shared, so the
// thread's CPU time is the figure that says what one core can do.
#include <chrono>
#include <cstdio>
#include <ctime>
#include <functional>
#include <string>

#include "synth/pixel_formats.h"
#include "synth/scene_renderer.h"

using namespace sf::synth;

static double cpuNow() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
static double wallNow() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Timing {
  double cpu_ms, wall_ms;
};

static Timing measure(int n, const std::function<void(int)> &f) {
  for (int i = 0; i < 2; ++i)
    f(i); // warm-up
  const double c0 = cpuNow(), w0 = wallNow();
  for (int i = 0; i < n; ++i)
    f(i + 2);
  return {(cpuNow() - c0) * 1e3 / n, (wallNow() - w0) * 1e3 / n};
}

int main(int argc, char **argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 20;
  std::printf("armsynth renderer benchmark (%d frames each, after 2 warm-up frames)\n", n);
  std::printf("%-34s %10s %10s %9s %9s %9s\n", "case", "cpu ms/f", "wall ms/f", "fps(cpu)",
              "target", "x base");
  struct Case {
    std::string name;
    int w, h;
    double target_fps;
    std::function<void(Scene &, RenderOptions &)> setup;
  };
  const Case cases[] = {
      {"default 1280x720", 1280, 720, 50, [](Scene &, RenderOptions &) {}},
      {"default 1920x1080", 1920, 1080, 25, [](Scene &, RenderOptions &) {}},
      {"default 1280x1024", 1280, 1024, 0, [](Scene &, RenderOptions &) {}},
      {"1920x1080 + instrument", 1920, 1080, 0,
       [](Scene &s, RenderOptions &) { s.instrument.enabled = true; }},
      {"1920x1080 + diffuse truth", 1920, 1080, 0,
       [](Scene &, RenderOptions &o) { o.diffuse = true; }},
      {"1920x1080 + lens distortion", 1920, 1080, 0,
       [](Scene &s, RenderOptions &) {
         s.camera.distortion = {-0.2, 0.05, 0, 0, 0};
       }},
      {"1280x720 + motion blur x3", 1280, 720, 0,
       [](Scene &s, RenderOptions &) { s.sensor.motion_blur = 3; }},
  };
  for (const Case &c : cases) {
    Scene s;
    RenderOptions o;
    c.setup(s, o);
    SceneRenderer R;
    R.configure(s, c.w, c.h);
    RenderedFrame f;
    cv::Mat out(c.h, c.w, CV_8UC4);
    const Timing t = measure(n, [&](int i) {
      R.render(i, i * 0.02, f, o);
      convertBgr(f.bgr, out, PixelFormat::BGRx);
    });
    // Baseline: fill a BGR frame and convert it to BGRx.
    cv::Mat3b bgr(c.h, c.w);
    const Timing b = measure(n, [&](int i) {
      bgr.setTo(cv::Scalar(i & 255, 90, 160));
      convertBgr(bgr, out, PixelFormat::BGRx);
    });
    char target[32] = "-";
    if (c.target_fps > 0)
      std::snprintf(target, sizeof target, ">= %.0f", c.target_fps);
    std::printf("%-34s %10.2f %10.2f %9.1f %9s %9.1f\n", c.name.c_str(), t.cpu_ms, t.wall_ms,
                1000.0 / t.cpu_ms, target, t.cpu_ms / b.cpu_ms);
  }
  // Output conversions at 1080p.
  Scene s;
  SceneRenderer R;
  R.configure(s, 1920, 1080);
  RenderedFrame f;
  R.render(0, 0, f);
  for (auto fmt : {PixelFormat::BGRx, PixelFormat::RGB, PixelFormat::UYVY}) {
    cv::Mat out(1080, 1920,
                fmt == PixelFormat::UYVY  ? CV_8UC2
                : fmt == PixelFormat::RGB ? CV_8UC3
                                          : CV_8UC4);
    const Timing t = measure(n, [&](int) { convertBgr(f.bgr, out, fmt); });
    const char *name = fmt == PixelFormat::BGRx ? "BGRx" : fmt == PixelFormat::RGB ? "RGB" : "UYVY";
    std::printf("%-34s %10.2f %10.2f %9s %9s %9s\n",
                (std::string("convert 1080p to ") + name).c_str(), t.cpu_ms, t.wall_ms, "-", "-",
                "-");
  }
  return 0;
}
