/* Benchmark: lookup of the design's 4-link chain (camera -> endoscope_locator -> tracker ->
 * base_locator -> sf_base, two moving links with 10 s of 100 Hz samples each) at interpolated
 * times, against a baseline that only composes the same four poses (no buffers, no
 * interpolation, no lock), measured in the same run. Goal: <= 2 us per lookup. */
#include "tf/transform_tree.h"

#include <chrono>
#include <cstdio>
#include <random>
#include <vector>

using namespace sf::tf;
using Clock = std::chrono::steady_clock;

static Pose pose(double a, double x) {
  Pose p;
  p.q = Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d(0.3, 1, 0.2).normalized()));
  p.t = Eigen::Vector3d(x, 2 * x, 1000 + x);
  return p;
}

int main() {
  TransformTree tree;
  tree.addStatic("endoscope_locator", "camera", pose(0.2, 5));
  tree.addStatic("base_locator", "sf_base", pose(-0.3, 40));
  const int endo = tree.addMoving("tracker", "endoscope_locator");
  const int base = tree.addMoving("tracker", "base_locator");
  const int64_t step = 10000000; /* 100 Hz */
  for (int i = 0; i < 1000; ++i) {
    tree.insert(endo, i * step, pose(0.001 * i, 0.1 * i));
    tree.insert(base, i * step, pose(-0.0005 * i, 0.05 * i));
  }
  TransformTree::Path path;
  TreeLookup fail;
  if (!tree.resolve("sf_base", "camera", &path, &fail)) {
    std::fprintf(stderr, "%s\n", fail.message.c_str());
    return 1;
  }
  LookupParams params;
  std::mt19937 rng(1);
  std::uniform_int_distribution<int64_t> u(step, 999 * step);
  std::vector<int64_t> times(4096);
  for (auto &t : times)
    t = u(rng) | 1; /* odd ns: never exactly on a sample */
  const int N = 400000;

  double sink = 0;
  /* baseline: compose 4 poses (what any chain evaluation must at least do) */
  std::vector<Pose> a(4096), b(4096);
  for (size_t i = 0; i < a.size(); ++i) {
    a[i] = pose(0.001 * i, i);
    b[i] = pose(-0.001 * i, i);
  }
  const Pose s1 = pose(0.2, 5), s2 = pose(-0.3, 40);
  auto t0 = Clock::now();
  for (int i = 0; i < N; ++i) {
    const Pose r = (b[i & 4095] * s2).inverse() * (a[i & 4095] * s1);
    sink += r.t.x();
  }
  const double base_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / N;

  t0 = Clock::now();
  for (int i = 0; i < N; ++i) {
    const TreeLookup r = tree.lookup(path, times[i & 4095], params);
    sink += r.pose.t.x();
  }
  const double chain_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / N;

  t0 = Clock::now();
  for (int i = 0; i < N / 4; ++i) {
    const TreeLookup r = tree.lookup("sf_base", "camera", times[i & 4095], params);
    sink += r.pose.t.x();
  }
  const double named_ns =
      std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / (N / 4);

  TransformTree::Path one;
  tree.resolve("tracker", "endoscope_locator", &one, &fail);
  t0 = Clock::now();
  for (int i = 0; i < N; ++i) {
    const TreeLookup r = tree.lookup(one, times[i & 4095], params);
    sink += r.pose.t.x();
  }
  const double one_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / N;

  t0 = Clock::now();
  int64_t ts = 1000 * step;
  for (int i = 0; i < N; ++i) {
    tree.insert(endo, ts, pose(0.001, 0.1));
    ts += step;
  }
  const double insert_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / N;

  std::printf(
      "transformation tree lookup (%d iterations, buffers of 1000 samples per moving link)\n", N);
  std::printf("| case | time per call (ns) | ratio to baseline |\n|---|---:|---:|\n");
  std::printf("| baseline: compose the 4 poses, no buffers | %.1f | 1.00 |\n", base_ns);
  std::printf("| 1 moving link, interpolated | %.1f | %.2f |\n", one_ns, one_ns / base_ns);
  std::printf("| 4-link chain, 2 moving, interpolated (resolved path) | %.1f | %.2f |\n", chain_ns,
              chain_ns / base_ns);
  std::printf("| 4-link chain by frame names (path resolved per call) | %.1f | %.2f |\n", named_ns,
              named_ns / base_ns);
  std::printf("| insert one sample (in order, with pruning) | %.1f | %.2f |\n", insert_ns,
              insert_ns / base_ns);
  std::printf("goal: 4-link chain <= 2000 ns: %s (%.0f ns)\n", chain_ns <= 2000 ? "met" : "MISSED",
              chain_ns);
  return sink == 42.0 ? 2 : 0;
}
