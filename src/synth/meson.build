sf_algo_sources += files(
  'circle_projection.cpp',
  'mesh_raster.cpp',
  'pcc_arm.cpp',
  'pixel_formats.cpp',
  'pose_streams.cpp',
  'random_scene.cpp',
  'scene.cpp',
  'scene_motion.cpp',
  'scene_renderer.cpp',
  'tissue_texture.cpp',
)
