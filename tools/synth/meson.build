# sf-synth-export: datasets (PNG frames, masks, diffuse images, truth JSON Lines, side streams)
# from the renderer of src/synth; the truth JSON comes from the metadata library, so it has the
# schema metajson writes.
sf_synth_export = executable('sf-synth-export', 'sf-synth-export.cpp',
  include_directories : [config_inc, include_directories('../../gst')],
  dependencies : [sf_algos_dep, sf_meta_dep, gst_dep, gst_video_dep],
  install : true)
