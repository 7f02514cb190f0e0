# @package _global_
# Held-out test data for a model trained on train_mix: its conditions (vehicle mix, drawn
# irregularity amplitude) with another seed; no run of it is ever trained on. ~30 s on 2 cores
defaults:
  - train_mix
  - _self_

dataset:
  name: test_mix
  n_runs: 64
  seed: 47
