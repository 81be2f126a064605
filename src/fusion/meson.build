sf_algo_sources += files('connector_model.cpp', 'deviation.cpp', 'backbone_spline.cpp', )
