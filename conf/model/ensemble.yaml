# The mean of the gradient-boosted trees (as conf/model/gbrt.yaml) and of three small neural
# networks (multilayer perceptrons on the standardized features, seeds ${seed}, +1, +2), each
# half weighted. The trees' and the networks' errors are only partly correlated: on the
# development test sets the mean scored R2 +0.005-0.02 above the trees alone, most on the
# unseen vehicle (docs/training.md, "A stronger model"). Fit 75 s on 870 runs, 155 s on 1740 (2 cores).
ensemble:
  scaler: standard          # the networks need it; the trees are unaffected by it
  regressor:
    _target_: sklearn.ensemble.VotingRegressor
    _convert_: all          # plain lists of (name, estimator) pairs for scikit-learn
    estimators:
      - - gbrt
        - _target_: sklearn.ensemble.HistGradientBoostingRegressor
          max_iter: 500
          learning_rate: 0.05
          max_leaf_nodes: 31
          min_samples_leaf: 20
          l2_regularization: 1.0
          random_state: ${seed}
      - - mlp
        - _target_: pipeline.learning.estimators.SeedAveragedRegressor
          n_seeds: 3
          random_state: ${seed}
          estimator:
            _target_: sklearn.neural_network.MLPRegressor
            hidden_layer_sizes: [256, 256, 256]
            alpha: 0.001          # L2 penalty
            max_iter: 400         # epochs at most, stopped early when the score on 10 % of
            early_stopping: true  # the training windows has not improved for 20 epochs
            n_iter_no_change: 20
