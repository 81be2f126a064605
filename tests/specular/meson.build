# despecular: algorithm unit tests, element tests, benchmark.
specular_test_common = files('baseline_opencv.cpp')

bench_despecular = executable('bench_despecular',
  'bench_despecular.cpp', specular_test_common,
  dependencies : [sf_algos_dep],
  install : false)
benchmark('despecular', bench_despecular,
  args : [meson.project_source_root() / '..' / 'shared' / 'data' / 'sihr-shen'],
  suite : 'specular', env : sf_test_env, timeout : 600)
