sf_algo_sources += files(
  'band_contours.cpp',
  'circle_pose.cpp',
  'ellipse.cpp',
  'edge_prediction.cpp',
  'ellipse_fit.cpp',
  'green_mask.cpp',
  'band_pose.cpp',
  'band_fit.cpp',
  'center_covariance.cpp',
  'ring_identity.cpp',
  'ring_detector.cpp',
  'subpixel_edges.cpp',
)
