"""The errors of the configuration package (each message one line, naming the key or name)."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["ConfigError", "StagePathError"]


class ConfigError(ValueError):
    """An invalid configuration. ``problems`` lists each one (key path: what is wrong)."""

    def __init__(self, problems: Sequence[str], source: str | None = None) -> None:
        self.problems = list(problems)
        where = f" in {source}" if source else ""
        super().__init__(f"config error{where}: " + "; ".join(self.problems))


class StagePathError(ValueError):
    """Named inputs/outputs of a stage that its registry spec does not declare, or lacks.

    Raised by :func:`pinnpce.config.check_stage_paths` (the ``pinnpce run`` command line
    and every per-case stage); ``problems`` lists each one.
    """

    def __init__(self, stage: str, problems: Sequence[str]) -> None:
        self.stage = stage
        self.problems = list(problems)
        super().__init__(f"stage {stage!r}: " + "; ".join(self.problems))
