"""What the ``decay`` and ``validate`` stages share: settings with defaults, checked inputs.

* :func:`section_settings`: a config section over its defaults (the same defaults as
  ``workflow/schemas/sections/<section>.schema.yaml``, so a stage called with ``{}``
  behaves as the validated config would), unknown keys refused by name;
* :func:`load_checked_surrogate`: the trained PINN, refused when it was trained for
  another case or other ``pde`` settings than the stage's (a stale model);
* :func:`case_components`: the component subset entering every norm.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pinnpce.analysis.spacetime_norms import AnalysisError

__all__ = ["case_components", "load_checked_surrogate", "section_settings"]


def section_settings(section: Mapping[str, Any] | None, defaults: Mapping[str, Any],
                     where: str) -> dict[str, Any]:
    """``section`` over ``defaults``; ``None`` values take the default.

    Raises:
        AnalysisError: a key not in ``defaults`` (names it, the closest match and
            the accepted keys, prefixed by ``where``, e.g. ``"burgers.decay"``).
    """
    given = dict(section or {})
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        hints = [f"{k!r}" + (f" (did you mean {close[0]!r}?)" if (
            close := difflib.get_close_matches(k, list(defaults), n=1)) else "")
            for k in unknown]
        raise AnalysisError(f"{where}: unknown key(s) {', '.join(hints)}; "
                            f"accepted: {sorted(defaults)}")
    out = dict(defaults)
    out.update({k: v for k, v in given.items() if v is not None})
    return out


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
