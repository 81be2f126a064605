# ringdetect: unit tests of every step on rendered scenes with exact ground truth, element tests,
# and the benchmark (meson test -C build --benchmark --suite ring).
ring_scene_lib = static_library('ring_scene', 'ring_scene.cpp',
  dependencies : [sf_algos_dep])
ring_scene_dep = declare_dependency(link_with : ring_scene_lib, dependencies : [sf_algos_dep])

foreach t : ['green_mask', 'ellipse_fit', 'band_contours', 'subpixel_edges', 'circle_pose',
             'band_pose', 'band_fit', 'ring_identity', 'ring_detector', 'ring_branch',
             'center_covariance', 'ring_far', 'edge_prediction', 'ring_temporal',
             'tube_continuation']
  exe = executable('test_ring_' + t, 'test_' + t + '.cpp',
    dependencies : [ring_scene_dep, gtest_dep])
  test('ring_' + t, exe, env : sf_test_env, suite : 'ring', timeout : 120)
endforeach

if gst_check_dep.found()
  gst_ringdetect_test = executable('test_gst_ringdetect', 'test_gst_ringdetect.cpp',
    dependencies : [ring_scene_dep] + sf_gst_test_deps)
  test('ring_gst_ringdetect', gst_ringdetect_test, env : sf_test_env, suite : 'ring',
    timeout : 120, depends : [sf_plugin])
endif

bench_ringdetect = executable('bench_ringdetect', 'bench_ringdetect.cpp',
  dependencies : [ring_scene_dep, dependency('opencv4'), gst_video_dep])
benchmark('ring_bench_ringdetect', bench_ringdetect, env : sf_test_env, suite : 'ring',
  timeout : 1800)
benchmark('ring_bench_seed_spread', find_program('bench_seed_spread.sh'),
  args : [bench_ringdetect.full_path(), '--track-edges'], depends : [bench_ringdetect],
  env : sf_test_env, suite : 'ring', timeout : 1800)
bench_edge_efficiency = executable('bench_edge_efficiency', 'bench_edge_efficiency.cpp',
  dependencies : [sf_algos_dep, dependency('opencv4')])
benchmark('ring_bench_edge_efficiency', bench_edge_efficiency, env : sf_test_env,
  suite : 'ring', timeout : 600)
