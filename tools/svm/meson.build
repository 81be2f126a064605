sf_svm_train = executable('sf-svm-train', 'sf-svm-train.cpp',
  dependencies : [sf_algos_dep],
  install : true)
