# Specular highlight removal (despecular): one algorithm per file.
sf_algo_sources += files(
  'shen_cai.cpp',
  'miyazaki.cpp',
  'intensity_ratio.cpp',
  'core_inpaint.cpp',
  'despecular.cpp',
)
