# The mean of the ensemble (conf/model/ensemble.yaml) and the CNN on raw windows
# (conf/model/cnn.yaml), both fitted in the same run (pipeline/learning/blend.py): their errors
# are only partly correlated (docs/training.md, "A deep baseline"). make train-cnn trains it.
defaults:
  - ensemble
  - cnn
  - _self_
blend:
  scaler: none              # the members scale their own inputs
  regressor:
    _target_: pipeline.learning.blend.MeanOfModels
    members: [ensemble, cnn]
