"""Dataset generation: one run, the pool backends, the Hydra generate app with resume."""
