# Where things go, relative to the folder the command runs in (both gitignored).
data_dir: data   # datasets, validation, models, bench
log_dir: logs    # Hydra run folders: resolved config, overrides, the run's log
