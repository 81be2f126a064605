sf_public_headers = files(
  'gst/stiffflop/stiffflop.h',
  'gst/stiffflop/sf-detection-meta.h',
  'gst/stiffflop/sf-truth-meta.h',
  'gst/stiffflop/sf-meta-json.h',
  'gst/stiffflop/sf-deviation-message.h',
)
install_headers(sf_public_headers, subdir : 'gstreamer-' + api_version / 'gst' / 'stiffflop')
sf_public_inc = include_directories('.')
