"""Where the shipped Hydra configs are: ``conf/`` beside the package in a checkout, or
``pipeline/conf`` inside an installed wheel (the same files, shipped as package data)."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]


def config_dir() -> Path:
    """The folder holding ``generate.yaml``, ``train.yaml``, ``validate.yaml`` and the groups."""
    for candidate in (_PACKAGE / "conf", _PACKAGE.parent / "conf"):
        if (candidate / "generate.yaml").is_file():
            return candidate
    raise FileNotFoundError(f"no Hydra config folder found beside {_PACKAGE} (looked for conf/generate.yaml)")


CONF_DIR = str(config_dir())
