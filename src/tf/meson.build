sf_algo_sources += files(
  'rigid_pose.cpp',
  'pose_buffer.cpp',
  'transform_tree.cpp',
  'pose_sample.cpp',
  'locator_geometry.cpp',
  'hand_eye.cpp',
)
