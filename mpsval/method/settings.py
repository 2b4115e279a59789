"""The settings of the method: each field of MethodOptions with its default, a one-line description
and what it allows, declared by the part of the method that reads it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


class OptionError(ValueError):
    """An option value or combination that the solver refuses."""


@dataclass(frozen=True)
class Setting:
    """One field of MethodOptions: its default, a one-line description and what it allows.

    ``choices`` for a value picked from a list; ``low``/``high`` for a number in a closed range
    (``integer`` for whole numbers); neither for a flag (true or false)."""

    name: str
    default: Any
    doc: str
    low: float | None = None
    high: float | None = None
    integer: bool = False
    choices: tuple | None = None

    @property
    def annotation(self) -> type:
        if self.choices is not None:
            return type(self.default)
        if self.low is None:
            return bool
        return int if self.integer else float

    def check(self, value: Any) -> None:
        """Refuses ``value`` with a message naming the field and what it allows."""
        name = self.name
        if self.choices is not None:
            if value not in self.choices:
                raise OptionError(f"{name} = {value!r} is not allowed; choose one of "
                                  f"{', '.join(str(choice) for choice in self.choices)}")
        elif self.low is None:
            if not isinstance(value, bool):
                raise OptionError(f"{name} must be true or false, got {value!r}")
        elif self.integer:
            if not isinstance(value, int) or isinstance(value, bool) or not self.low <= value <= self.high:
                raise OptionError(f"{name} = {value!r} must be an integer in {self.low}..{self.high}")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise OptionError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value) or not self.low <= value <= self.high:
                raise OptionError(f"{name} = {value!r} is out of range; allowed {self.low} <= {name} <= {self.high}")

    def metadata(self) -> dict[str, Any]:
        allowed = self.choices if self.choices is not None else (self.low, self.high) if self.low is not None else (False, True)
        return {"doc": self.doc, "allowed": allowed}
