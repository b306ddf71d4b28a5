"""The base of every frozen settings dataclass built from a validated config section.

The defaults of every section live in ONE place, its schema
``src/pinnpce/config/schemas/sections/<section>.schema.yaml`` (``workflow/schemas/`` in
a checkout); ``config/config.yaml`` holds the paper's per-case values. A stage fills its
section with the schema's defaults (:func:`pinnpce.config.fill_section`) and turns it into
the settings dataclass of the library package that uses it
(:class:`pinnpce.solvers.reference.ReferenceSettings`, :class:`pinnpce.pinn.PinnConfig`,
``pinnpce.smpc.experiments.settings``, ``pinnpce.analysis.settings``). The dataclasses hold
no default values of their own: :func:`settings_from_section` refuses a section with a key missing,
naming it (so no default is written twice), and an unknown key, naming the closest
accepted one.

It lives in the ``config`` leaf (which imports nothing else of the package), so every
library package may subclass :class:`SectionSettings`.
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from collections.abc import Mapping
from typing import Any, ClassVar, Self, TypeVar

__all__ = ["SettingsError", "SectionSettings", "settings_from_section", "settings_dict"]

T = TypeVar("T")


class SettingsError(ValueError):
    """A config section that does not make a settings object (the message names the key)."""


def _frozen(value: Any) -> Any:
    """Lists as tuples (recursively), so a frozen settings object cannot be changed in place."""
    if isinstance(value, list | tuple):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, Mapping):
        return {k: _frozen(v) for k, v in value.items()}
    return value


def settings_from_section(cls: type[T], section: Mapping[str, Any] | T | None, where: str) -> T:
    """``cls(**section)`` for a frozen dataclass ``cls`` whose fields are the section's keys.

    Args:
        cls: the settings dataclass; a field whose type is itself a dataclass is built
            from the nested mapping (``smpc.chance``).
        section: the section with every key present (as :func:`pinnpce.config.fill_section`
            returns it), or an instance of ``cls`` (returned unchanged).
        where: the key path for messages, e.g. ``"burgers.smpc"``.

    Raises:
        SettingsError: an unknown key (with the closest accepted one) or a missing key.
    """
    if isinstance(section, cls):
        return section
    if section is not None and not isinstance(section, Mapping):
        raise SettingsError(f"{where}: expected a mapping of settings, got "
                            f"{type(section).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    given = dict(section or {})
    unknown = sorted(set(given) - set(names))
    if unknown:
        hints = [f"{key!r}" + (f" (did you mean {close[0]!r}?)" if (
            close := difflib.get_close_matches(str(key), names, n=1)) else "") for key in unknown]
        raise SettingsError(f"{where}: unknown key(s) {', '.join(hints)}; accepted: "
                            f"{', '.join(names)}")
    missing = [name for name in names if name not in given]
    if missing:
        name = where.split(".", 1)[-1]
        raise SettingsError(
            f"{where}: missing key(s) {', '.join(missing)}: set them in the config, or fill "
            f"the section with its schema's defaults (pinnpce.config.fill_section({name!r}, ...))")
    hints = typing.get_type_hints(cls)
    values = {}
    for name in names:
        kind = hints.get(name)
        if isinstance(kind, type) and dataclasses.is_dataclass(kind):
            values[name] = settings_from_section(kind, given[name], f"{where}.{name}")
        else:
            values[name] = _frozen(given[name])
    return cls(**values)


def settings_dict(settings: Any) -> dict[str, Any]:
    """The settings as a plain JSON-ready dict (nested dataclasses as dicts, tuples as lists)."""

    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, list | tuple):
            return [plain(v) for v in value]
        if isinstance(value, Mapping):
            return {k: plain(v) for k, v in value.items()}
        return value

    return plain(settings)


class SectionSettings:
    """Base of a frozen settings dataclass of one config section (``SECTION``, e.g. "smpc")."""

    SECTION: ClassVar[str]

    @classmethod
    def from_section(cls, section: Mapping[str, Any] | Self, where: str | None = None) -> Self:
        """From the section as validated and filled (every key present), or an instance;
        ``where`` is the key path of messages (default ``SECTION``)."""
        return settings_from_section(cls, section, where or cls.SECTION)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (nested settings as dicts, tuples as lists)."""
        return settings_dict(self)
