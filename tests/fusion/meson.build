# fusion: control model vs. vision deviation, deviationsink.
test('fusion-deviation', executable('test_deviation', 'test_deviation.cpp',
    dependencies : [sf_algos_dep, gtest_dep]),
  env : sf_test_env, suite : 'fusion', timeout : 60)

test('fusion-deviationsink', executable('test_deviationsink', 'test_deviationsink.cpp',
    include_directories : [config_inc],
    dependencies : sf_gst_test_deps + [eigen_dep, dependency('gstreamer-app-1.0')]),
  env : sf_test_env, suite : 'fusion', timeout : 120)

if python3.found()
  test('fusion-example', python3, args : [files('test_example.py')],
    env : sf_test_env, suite : 'fusion', timeout : 60)
endif

if get_option('benchmarks')
  benchmark('fusion-deviationsink', executable('bench_deviationsink', 'bench_deviationsink.cpp',
      include_directories : [config_inc],
      dependencies : sf_gst_test_deps + [eigen_dep]),
    env : sf_test_env, suite : 'fusion', timeout : 120)
endif

if fs.exists(meson.project_source_root() / 'gst' / 'gstarmsynthsrc.cpp')
  test('fusion-e2e-synth', executable('test_e2e_deviation', 'test_e2e_deviation.cpp',
      include_directories : [config_inc],
      dependencies : sf_gst_test_deps),
    env : sf_test_env, suite : 'fusion', timeout : 180)
endif

# The whole observer on 10,000 unperturbed frames (issue 9's false-alarm goal): about 10 minutes
# at 1080p on an idle core pair; run it alone with
#   meson test -C build --benchmark fusion-false-alarms -v
if get_option('benchmarks') and python3.found() and fs.exists(
    meson.project_source_root() / 'gst' / 'gstarmsynthsrc.cpp')
  benchmark('fusion-false-alarms', python3, args : [files('bench_false_alarms.py')],
    env : sf_test_env, suite : 'fusion', timeout : 3600)
  # A scripted 5 mm deviation through the real detectors: alarm delay with and without the
  # uncertainty margin (300 frames, about a minute)
  benchmark('fusion-alarm-delay', python3, args : [files('bench_alarm_delay.py')],
    env : sf_test_env, suite : 'fusion', timeout : 1200)
endif
