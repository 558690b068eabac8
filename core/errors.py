"""Exceptions with messages a user can act on.

Every error that comes from bad *input* (a spec, an override, plugin params, an image, a checkpoint,
a target file) derives from :class:`InputError`; the CLI prints its message on one line and exits
with code 2. Anything else is a bug or an environment problem and exits with code 1.
"""

from __future__ import annotations

from dataclasses import dataclass


class ManipipeError(Exception):
    """Base class of every error manipipe raises on purpose."""


class InputError(ManipipeError, ValueError):
    """Bad input given by the user: the message names what was wrong and the valid choices."""


@dataclass(frozen=True)
class SourceLocation:
    """A position in a source file (1-based line and column)."""

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@dataclass(frozen=True)
class SpecProblem:
    """One problem found in a pipeline spec: where it is, which field, and what is wrong."""

    location: SourceLocation
    field: str
    message: str

    def __str__(self) -> str:
        field = f" {self.field}:" if self.field else ""
        return f"{self.location}:{field} {self.message}"


class SpecError(InputError):
    """A spec (or an override) has one or more problems; each prints as one line."""

    def __init__(self, problems: list[SpecProblem]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


class InvalidInputError(InputError):
    """A component was handed data it cannot use (wrong image shape, corrupt checkpoint, ...)."""


class PluginError(ManipipeError):
    """A plugin could not be found, loaded or built."""


class UnknownPluginError(PluginError, InputError):
    """A spec names a component that no loaded plugin provides."""
