"""Saved models: the bundle ``pipeline.train`` writes, loading it, and whether a dataset fits it.

A bundle (``model.skops``, ``models/<model>.skops``) is a dict: ``name``, ``pipeline`` (the
fitted scikit-learn estimator), ``feature_names``, ``label``, ``window`` and ``features`` (the
window and feature settings its inputs were computed with) and ``dataset`` (``path``,
``name`` and ``fit``: :func:`fit_config` of the training dataset).

A dataset *fits* a model when its signals hold the model's label and input columns and it was
measured like the training data: equal :data:`FIT_KEYS` of the dataset config (sample rate,
sensor chain, vehicle or vehicle mix, track set, element diameters; these decide what the
spectra mean).
The track conditions (support profile, irregularity, speed, payload, seed, run count) may
differ: scoring on other conditions is what evaluation is for.

Loading a model runs none of its code: bundles are stored with ``skops.io`` (a zip of a JSON
schema and numpy arrays, no pickle), and :func:`load_bundle` first reads the schema and
refuses a file that names any type outside :data:`SAVED_TYPES` (the types ``pipeline.train``
saves), then loads it with exactly those types trusted. A pickle (``.joblib``, ``.pkl``) is
never loaded (docs/training.md, "Trust model"). A window model (``model=cnn``, ``model=blend``) is saved as its
state (:meth:`pipeline.learning.cnn.WindowCNN.to_state`: settings and NumPy arrays, the same
trusted types) and rebuilt from it on loading.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

from pipeline import storage
from pipeline.config.checks import config_error
from pipeline.config.typed import build
from pipeline.learning.features import FeatureSpec
from pipeline.learning.windows import WindowConfig

__all__ = ["FIT_KEYS", "BUNDLE_KEYS", "INPUT_COLUMNS", "MODEL_FILE", "SUFFIX", "SAVED_TYPES", "fit_config",
           "dataset_fit", "save_bundle", "bundle_types", "load_bundle", "load_bundles", "bundle_specs", "check_fit"]

log = logging.getLogger(__name__)

#: dataset config keys (meta/info.json ``config``) that must be equal for a model's features to mean the same
FIT_KEYS = ("sim.output_rate_hz", "sensor", "vehicle", "scenario.vehicles", "infrastructure", "modeling")
BUNDLE_KEYS = ("name", "pipeline", "feature_names", "label", "window", "features")
#: signal columns the features are computed from
INPUT_COLUMNS = ("t_s", "x_m", "acc_ms2")
_ABSENT = object()
#: the suffix of a saved bundle, and the main model's file in a folder of pipeline.train
SUFFIX = ".skops"
MODEL_FILE = "model" + SUFFIX
#: suffixes of pickles: never loaded (unpickling runs code the file names)
PICKLE_SUFFIXES = (".joblib", ".pkl", ".pickle")
#: every type a bundle of pipeline.train may hold (module.qualname, as skops names them): the
#: bundle's containers and scalars, the estimators of learning/estimators.py and conf/model/,
#: and the fitted state they carry. A file naming any other type is refused before loading.
SAVED_TYPES = (
    "builtins.dict", "builtins.list", "builtins.str", "builtins.tuple",
    "numpy.ndarray", "numpy.float64", "numpy.int64", "numpy.uint64", "numpy.bool_",
    "numpy.random._generator.Generator", "numpy.random.mtrand.RandomState",
    "sklearn.pipeline.Pipeline",
    "sklearn.preprocessing._data.StandardScaler", "sklearn.preprocessing._data.RobustScaler",
    "sklearn.dummy.DummyRegressor",
    "sklearn.linear_model._ridge.Ridge",
    "sklearn.ensemble._voting.VotingRegressor",
    "sklearn.ensemble._hist_gradient_boosting.gradient_boosting.HistGradientBoostingRegressor",
    "sklearn.ensemble._hist_gradient_boosting.binning._BinMapper",
    "sklearn.ensemble._hist_gradient_boosting.predictor.TreePredictor",
    "sklearn._loss.loss.HalfSquaredError", "sklearn._loss._loss.CyHalfSquaredError",
    "sklearn._loss.link.IdentityLink", "sklearn._loss.link.Interval",
    "sklearn.neural_network._multilayer_perceptron.MLPRegressor",
    "sklearn.neural_network._stochastic_optimizers.AdamOptimizer",
    "sklearn.utils._bunch.Bunch",
    "pipeline.learning.estimators.PeakFrequencyRegressor",
    "pipeline.learning.estimators.SeedAveragedRegressor",
)


def fit_config(config: dict) -> dict[str, Any]:
    """The :data:`FIT_KEYS` parts of a dataset config, flat: ``{"sensor.name": "axlebox", ...}``
    (a part the config lacks is left out)."""
    import pandas as pd

    parts: dict[str, Any] = {}
    for key in FIT_KEYS:
        node: Any = config or {}
        for part in key.split("."):
            node = node.get(part, _ABSENT) if isinstance(node, dict) else _ABSENT
        if node is not _ABSENT and node != {}:  # an empty vehicle mix: the runs use ``vehicle``
            parts[key] = node
    if not parts:
        return {}
    return {k: v for k, v in pd.json_normalize(parts, sep=".").iloc[0].to_dict().items()}


def dataset_fit(root: str | os.PathLike) -> tuple[dict[str, Any], list[str], str | None]:
    """(:func:`fit_config`, signal column names, dataset name) from ``meta/info.json``."""
    info = storage.read_info(Path(root))
    config = info.get("config") or {}
    columns = [c["name"] for c in (info.get("schema") or {}).get("signals", [])]
    return fit_config(config), columns, (config.get("dataset") or {}).get("name")


def bundle_types(file: str | os.PathLike) -> set[str]:
    """Every type (``module.class``) the skops file ``file`` names, read from its JSON schema
    (nothing is constructed, no code of the file runs)."""
    import json
    import zipfile

    found: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            if "__class__" in node or "__module__" in node:
                found.add(f"{node.get('__module__')}.{node.get('__class__')}")
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    with zipfile.ZipFile(file) as z:
        walk(json.loads(z.read("schema.json")))
    return found


def save_bundle(bundle: dict[str, Any], file: str | os.PathLike) -> None:
    """Write ``bundle`` to ``file`` with ``skops.io``; a ValueError (and no file) if it holds a
    type outside :data:`SAVED_TYPES` (add it there only if loading it runs no code)."""
    import skops.io

    file = Path(file)
    skops.io.dump(bundle, file)
    extra = sorted(bundle_types(file) - set(SAVED_TYPES))
    if extra:
        file.unlink()
        raise ValueError(f"model {bundle.get('name')!r} holds types outside pipeline.learning.bundle.SAVED_TYPES: "
                         f"{extra}")


def load_bundle(path: str | os.PathLike, key: str = "model_path") -> dict[str, Any]:
    """The bundle at ``path`` (a ``.skops`` file, or a folder holding ``model.skops``),
    checked; a :class:`~pipeline.config.checks.ConfigError` naming ``key`` otherwise. A
    pickle, or a file naming a type outside :data:`SAVED_TYPES`, is refused unread."""
    import skops.io

    p = Path(path)
    file = p / MODEL_FILE if p.is_dir() else p
    wanted = f"a model written by pipeline.train: its folder (holding {MODEL_FILE}) or a {SUFFIX} bundle"
    pickle = file if file.suffix in PICKLE_SUFFIXES else next(
        (f for f in sorted(p.glob("model.*")) if f.suffix in PICKLE_SUFFIXES), None) if p.is_dir() else None
    if pickle is not None and (pickle == file or not file.is_file()):
        raise config_error(key, str(path), f"{wanted}; {pickle} is a pickle, which runs code when "
                           f"loaded: not loaded (retrain with pipeline.train, which writes {MODEL_FILE})")
    if not file.is_file():
        raise config_error(key, str(path), f"{wanted}; no such file: {file}")
    try:
        types = bundle_types(file)
    except Exception as exc:  # not a zip, no schema: a truncated or foreign file
        raise config_error(key, str(path), f"{wanted}; {file} does not load ({type(exc).__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    untrusted = sorted(types - set(SAVED_TYPES))
    if untrusted:
        raise config_error(key, str(path), f"{wanted}; {file} names types pipeline.train does not save, "
                           f"not loaded: {untrusted}")
    try:
        bundle = skops.io.load(file, trusted=list(SAVED_TYPES))
    except Exception as exc:  # a truncated or foreign file
        raise config_error(key, str(path), f"{wanted}; {file} does not load ({type(exc).__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    missing = [k for k in BUNDLE_KEYS if not isinstance(bundle, dict) or k not in bundle]
    if missing:
        raise config_error(key, str(path), f"{wanted}; {file} lacks {missing}")
    window, spec = bundle_specs(bundle, key, str(path))
    if isinstance(bundle["pipeline"], dict):  # a window model's saved state (pipeline.learning.cnn)
        bundle["pipeline"] = _restore_window_model(bundle["pipeline"], key, str(path), wanted)
    if spec.names() != list(bundle["feature_names"]):
        raise config_error(key, str(path), f"a bundle whose feature_names are those of its features spec "
                           f"({len(spec.names())} names); {file} lists {len(bundle['feature_names'])} others "
                           "(written by another version of pipeline.learning?)")
    return bundle


def restore_state(state: dict[str, Any]) -> Any:
    """The fitted window model of a saved state, by its ``kind``: the CNN or a blend."""
    from pipeline.learning import blend, cnn

    if state.get("kind") == blend.STATE_KIND:
        return blend.MeanOfModels.from_state(state, restore_state)
    return cnn.WindowCNN.from_state(state)


def _restore_window_model(state: dict[str, Any], key: str, where: str, wanted: str) -> Any:
    """The fitted window model of a saved state (a dict of arrays and settings: no code runs
    but the network's own constructor); a ConfigError naming ``key`` when it does not load."""
    try:
        return restore_state(state)
    except ModuleNotFoundError as exc:
        raise config_error(key, where, f"{wanted}; this one is a window model, which needs {exc}") from None
    except Exception as exc:  # a state of another version, a tensor missing or of another shape
        raise config_error(key, where, f"{wanted}; its window model does not load ({type(exc).__name__}: "
                           f"{' '.join(str(exc).split())[:400]})") from None


def bundle_specs(bundle: dict[str, Any], key: str = "model_path", where: str = "") -> tuple[WindowConfig, FeatureSpec]:
    """The bundle's :class:`WindowConfig` and :class:`FeatureSpec` (validated)."""
    try:
        return build(WindowConfig, bundle["window"], "window"), build(FeatureSpec, bundle["features"], "features")
    except ValueError as exc:
        raise config_error(key, where, f"a bundle with a valid window and features spec ({exc})") from None


def load_bundles(path: str | os.PathLike, all_models: bool, key: str = "model_path") -> tuple[str, dict[str, dict]]:
    """(name of the main model, ``{name: bundle}``): the bundle at ``path``, and with
    ``all_models`` every ``models/*.skops`` beside it (the baselines included) that shares
    its label, window and features (a pickle there is left unread, with a warning)."""
    main = load_bundle(path, key)
    bundles = {main["name"]: main}
    folder = Path(path) if Path(path).is_dir() else None
    if all_models and folder is not None and (folder / "models").is_dir():
        for file in sorted((folder / "models").iterdir()):
            if file.suffix in PICKLE_SUFFIXES:
                log.warning("%s is a pickle, which runs code when loaded: not loaded", file)
            if file.suffix != SUFFIX:
                continue
            b = load_bundle(file, key)
            if all(b[k] == main[k] for k in ("label", "window", "features", "feature_names")):
                bundles.setdefault(b["name"], b)
    return main["name"], bundles


def check_fit(trained: dict[str, Any] | None, label: str, root: str | os.PathLike, key: str = "dataset_dir",
              trained_on: str = "the training data", allow_differences: bool = False,
              hint: str = "") -> list[str]:
    """Refuse (:class:`~pipeline.config.checks.ConfigError` naming ``key``) a dataset that
    lacks the label or an input column, or whose :data:`FIT_KEYS` differ from ``trained``
    (the training dataset's :func:`fit_config`; None: not known, not checked). A key only one
    of the two configs has (a dataset of another generator version) is a difference too,
    ``<absent>`` on the other side. Returns the differences, ``key: trained -> dataset``
    (empty, or accepted with ``allow_differences``)."""
    fit, columns, _ = dataset_fit(root)
    missing = [c for c in (label, *INPUT_COLUMNS) if c not in columns]
    if missing:
        raise config_error(key, str(root), f"a dataset whose signals hold the model's label and inputs "
                           f"{[label, *INPUT_COLUMNS]}; it lacks {missing} (it has {columns})")
    if trained is None:
        log.warning("the model does not record its training data's config: %s not checked", ", ".join(FIT_KEYS))
        return []
    absent = "<absent>"
    diffs = [f"{k}: {trained.get(k, absent)!r} -> {fit.get(k, absent)!r}" for k in sorted(set(trained) | set(fit))
             if trained.get(k, absent) != fit.get(k, absent)]
    if diffs and not allow_differences:
        raise config_error(key, str(root), f"a dataset measured like {trained_on} (equal {', '.join(FIT_KEYS)}); "
                           f"it differs in {'; '.join(diffs)}{hint}")
    for d in diffs:
        log.warning("dataset %s differs from %s in %s", root, trained_on, d)
    return diffs
