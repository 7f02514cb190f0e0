"""Configuration, the bottom layer: declared field checks and the one validator (checks), typed nodes from OmegaConf (typed), where the shipped configs are (paths), the Hydra app runner (app)."""
