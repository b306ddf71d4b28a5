"""What the ``decay`` and ``validate`` stages share: checked inputs.

(Their settings are :mod:`pinnpce.analysis.settings`, built from the sections the
schema filled.)

* :func:`load_checked_surrogate`: the trained PINN, refused when it was trained for
  another case or other ``pde`` settings than the stage's (a stale model);
* :func:`case_components`: the component subset entering every norm.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pinnpce.analysis.spacetime_norms import AnalysisError

__all__ = ["case_components", "load_checked_surrogate"]


def _normalise(pde: Mapping[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, list | tuple) else v for k, v in pde.items()}


def load_checked_surrogate(model_path: str | Path, case: str,
                           pde: Mapping[str, Any] | None, stage: str) -> Any:
    """:func:`pinnpce.pinn.surrogate.load_surrogate`, checked against the stage's case and pde.

    Raises:
        AnalysisError: the model was trained for another case or ``pde`` settings.
    """
    from pinnpce.pinn.surrogate import load_surrogate

    surrogate = load_surrogate(model_path)
    if surrogate.case.name != case:
        raise AnalysisError(f"{stage} stage: {model_path} was trained for case "
                            f"{surrogate.case.name!r}, not {case!r}; retrain it")
    if _normalise(dict(pde or {})) != _normalise(surrogate.pde_overrides):
        raise AnalysisError(f"{stage} stage: {model_path} was trained with pde "
                            f"{surrogate.pde_overrides}, but {case}.pde is {dict(pde or {})}; "
                            "rerun the train stage")
    return surrogate


def case_components(case: Any, wanted: Sequence[str] | None, where: str) -> list[int]:
    """Indices of ``wanted`` among ``case.components`` (all when ``None``)."""
    if wanted is None:
        return list(range(len(case.components)))
    missing = [c for c in wanted if c not in case.components]
    if missing or not wanted:
        raise AnalysisError(f"{where}: components {list(wanted)} must be a non-empty subset of "
                            f"{list(case.components)}")
    return [list(case.components).index(c) for c in wanted]
