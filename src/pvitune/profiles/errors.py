"""What can go wrong with a profile: invalid content (with field paths and lines) or a refused save."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a profile document."""

    path: str
    """Field path in the profile's own layout, e.g. `impedance.stiffness.value[3]`; empty for the whole file."""
    message: str
    """What is wrong, e.g. `must be >= 0`."""
    line: int | None = None
    """1-based line in the file where the field (or its nearest present parent) is, when known."""
    column: int | None = None
    """1-based column, given for YAML syntax errors only."""

    def __str__(self) -> str:
        where = ""
        if self.line is not None:
            where = f" (line {self.line}" + (f", column {self.column}" if self.column is not None else "") + ")"
        return f"{self.path or '(file)'}{where}: {self.message}"


class ProfileError(ValueError):
    """A profile document that cannot be used: `problems` lists every field at fault, in file order."""

    def __init__(self, problems: list[Problem], source: str = "<profile>") -> None:
        self.problems = tuple(sorted(problems, key=lambda p: (p.line is None, p.line or 0, p.path)))
        self.source = source
        first = str(self.problems[0]) if self.problems else "invalid profile"
        more = f" (and {len(self.problems) - 1} more)" if len(self.problems) > 1 else ""
        super().__init__(f"{source}: {first}{more}")

    @property
    def fields(self) -> dict[str, str]:
        """Field path -> problem, the shape of `ConfigError.fields` (for showing next to editors)."""
        return {p.path: p.message for p in self.problems}


class ProfileConflict(RuntimeError):
    """A save refused so as not to overwrite someone else's work: reload, reapply the change, save again."""


class ProfileExists(ProfileConflict):
    """Creating (or duplicating into) an id that already has a profile file."""


class ProfileLockTimeout(ProfileConflict):
    """Another process held the profile's lock for longer than the timeout."""
