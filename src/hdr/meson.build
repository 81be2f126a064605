sf_algo_sources += files(
  'exposure_fusion.cpp',
  'hdr_merge.cpp',
  'hsv_merge.cpp',
  'pair_analysis.cpp',
)
