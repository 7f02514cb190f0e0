"""Where the shipped Hydra configs are: ``pipeline/conf`` inside an installed wheel (the
top-level ``conf/`` shipped as package data, see ``[tool.setuptools]`` in pyproject.toml),
or ``conf/`` beside the package in a checkout (also with an editable install)."""

from __future__ import annotations

from collections.abc import Iterator
from importlib.resources import files
from pathlib import Path


def _candidates() -> Iterator[Path]:
    package = files("pipeline")
    if not isinstance(package, Path):  # e.g. a zip import: Hydra needs a folder on disk
        raise FileNotFoundError(f"the pipeline package is not on the file system ({package}); "
                                "install it as a wheel or from a checkout")
    yield package / "conf"  # installed wheel: the packaged copy
    yield package.parent / "conf"  # checkout (plain or editable install): conf/ beside pipeline/


def config_dir() -> Path:
    """The folder holding ``generate.yaml``, ``train.yaml``, ``validate.yaml`` and the groups."""
    looked = []
    for candidate in _candidates():
        if (candidate / "generate.yaml").is_file():
            return candidate.resolve()
        looked.append(str(candidate))
    raise FileNotFoundError(f"no Hydra config folder found (looked for generate.yaml in {', '.join(looked)})")


CONF_DIR = str(config_dir())
