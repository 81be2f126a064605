# Algorithms: plain C++17 with OpenCV and Eigen, no GStreamer. One static library that the
# plugin, the tools, the tests and the benchmarks link.
sf_algo_sources = []
sf_algo_deps = [opencv_dep, eigen_dep, thread_dep, m_dep]
foreach area : sf_areas
  if fs.is_dir(area)
    subdir(area)
  endif
endforeach

sf_algo_inc = include_directories('.')
sf_algos_lib = static_library('sf_algos', sf_algo_sources,
  include_directories : [sf_algo_inc, config_inc],
  dependencies : sf_algo_deps,
  pic : true,
  override_options : ['b_lundef=true'])
sf_algos_dep = declare_dependency(link_with : sf_algos_lib,
  include_directories : sf_algo_inc,
  dependencies : sf_algo_deps)
