# @package _global_
# make dataset: 8 runs of 500 m, about 20 s on 2 cores
dataset:
  name: small
  n_runs: 8
  seed: 2026
  root: ${paths.data_dir}/datasets        # the dataset lands in <root>/<name>/
  overwrite: false           # true: delete an existing dataset of that name first
