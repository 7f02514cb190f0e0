"""Typed configuration: one dataclass schema per config group, one validator, one error wording, the Hydra app runner."""
