# @package _global_
# Enough for the baseline regressor to learn (make train): 1024 runs of 500 m, 60-110 km/h,
# passenger load 0-8 t; about 35 minutes on 2 cores, ~1.3 GB. The learning curve of make train
# rose up to 435 of 512 runs (docs/training.md), so the preset has 1024.
# Domain randomisation: the track irregularity's amplitude x 0.5-2 (log-uniform; German high is
# x 1.64 German low) and the rail roughness +-6 dB, drawn per run, so that a model trained here
# meets a rougher line inside what it has seen (docs/training.md, "Harder conditions")
defaults:
  - override /sensor: axlebox   # the realistic accelerometer chain for training data

dataset:
  name: train_small
  n_runs: 1024
  seed: 11
sim:
  speed_kmh: 85.0
  speed_spread_kmh: 25.0
  payload_kg: [0.0, 8000.0]
  irregularity_scale: {min: 0.5, max: 2.0, dist: loguniform}
  roughness_offset_db: {min: -6.0, max: 6.0}
