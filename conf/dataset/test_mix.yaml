# @package _global_
# Held-out test data for a model trained on train_mix: its conditions (vehicle mix with wide
# tolerances, drawn irregularity amplitude and roughness level) with another seed; no run of
# it is ever trained on. ~80 s on 2 cores, ~150 MB
defaults:
  - train_mix
  - _self_

dataset:
  name: test_mix
  n_runs: 64
  seed: 48
