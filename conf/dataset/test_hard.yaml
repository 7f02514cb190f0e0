# @package _global_
# Held-out data for the default model of make train, measured in harder conditions than its
# training preset (docs/training.md, "Harder conditions"): a rougher irregularity class (German
# high against German low), speeds beyond the training range (110-125 km/h against 60-110),
# heavier payloads (8-12 t against 0-8 t) and four times the sensor noise (200 ug/sqrt(Hz)),
# otherwise train_small's conditions with another seed; ~2 min on 2 cores, ~130 MB
defaults:
  - train_small                 # the vehicle, track and sensor chain of the training preset ...
  - override /irregularity: german_high       # ... on a rougher class
  - _self_

dataset:
  name: test_hard
  n_runs: 48
  seed: 31
sim:
  speed_kmh: 117.5
  speed_spread_kmh: 7.5         # 110-125 km/h
  payload_kg: [8000.0, 12000.0]
  irregularity_scale: 1.0       # the class itself, not the training preset's spread of amplitudes
  roughness_offset_db: 0.0
sensor:
  noise_density_ms2_per_rthz: 1.96e-3   # 4 x the axle-box chain's 4.9e-4
