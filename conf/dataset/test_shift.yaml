# @package _global_
# Held-out data measured unlike the training data (docs/training.md): another vehicle
# (the loaded Y25 freight wagon, 22.5 t axle load, against the passenger coach), another
# irregularity class (German high-disturbance, against German low) and the axle-box sensor
# chain (noise on), otherwise train_small's conditions with another seed; train_mix contains
# neither the vehicle nor the class. make train-mix scores on it; ~25 s on 2 cores, ~90 MB
defaults:
  - train_small                 # sim.*, sensor: as the training preset ...
  - override /vehicle: freight_wagon_loaded   # ... but another vehicle
  - override /irregularity: german_high       # ... and another irregularity class
  - _self_

dataset:
  name: test_shift
  n_runs: 32
  seed: 30
sim:
  payload_kg: [0.0, 0.0]        # the loaded wagon carries its payload in its car-body mass
