"""The mean of fitted models: ``model=blend`` (``conf/model/blend.yaml``), the ensemble of
feature models and the CNN on raw windows averaged with equal weights. Their errors are only
partly correlated (docs/training.md, "A deep baseline"): the trees and networks of the
ensemble read normalised spectra, the CNN the raw signals.

A blend predicts through :func:`pipeline.learning.estimators.predict` (the mean of its
members' predictions, each from the features or the windows it reads) and is handled like a
window model: ``pipeline.train`` fits its members as entries of their own and then binds them
(:meth:`MeanOfModels.bind`). Saved as its state (:meth:`MeanOfModels.to_state`): each member
in its own saved form (a scikit-learn pipeline, or a window model's state), no pickle.
"""

from __future__ import annotations

from typing import Any

__all__ = ["STATE_KIND", "MeanOfModels"]

#: ``kind`` of a saved state (the ``pipeline`` entry of a bundle)
STATE_KIND = "pipeline.learning.blend.MeanOfModels"


class MeanOfModels:
    """The mean prediction [Hz] of the models named ``members`` (entries of the ``model`` group)."""

    def __init__(self, members: list[str] | tuple[str, ...] = ("ensemble", "cnn")):
        members = [str(m) for m in members]
        if len(members) < 2 or len(set(members)) != len(members):
            raise ValueError(f"members = {members!r} is not allowed: two or more distinct model names, "
                             "e.g. [ensemble, cnn]")
        self.members = members
        self.models: dict[str, Any] = {}

    def bind(self, fitted: dict[str, Any]) -> "MeanOfModels":
        """Take the fitted members (``{name: model}``, every one of :attr:`members`)."""
        missing = [m for m in self.members if m not in fitted]
        if missing:
            raise ValueError(f"blend: members {missing} were not fitted")
        self.models = {m: fitted[m] for m in self.members}
        return self

    def to_state(self) -> dict[str, Any]:
        return {"kind": STATE_KIND, "members": list(self.members),
                "models": {n: m.to_state() if hasattr(m, "to_state") else m for n, m in self.models.items()}}

    @classmethod
    def from_state(cls, saved: dict[str, Any], restore: Any) -> "MeanOfModels":
        """The blend of :meth:`to_state`; ``restore`` rebuilds a member saved as a state dict."""
        blend = cls(saved["members"])
        return blend.bind({n: restore(m) if isinstance(m, dict) else m for n, m in saved["models"].items()})
