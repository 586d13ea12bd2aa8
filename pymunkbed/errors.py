"""The errors every layer raises, and a key's physical range: the bottom layer.

Engines, fluid models and the scenario reader all refuse bad input with a
:class:`ScenarioError` naming the file (or ``--set``) and the key, which the CLI
prints on one line with exit status 2.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass


class ScenarioError(ValueError):
    """Bad input: the message names the file (or --set) and the key."""


class ScenarioWarning(UserWarning):
    """A value outside its key's physical range (:data:`RANGES`): the run goes on."""


@dataclass(frozen=True)
class Bounds:
    """A key's documented physical range, SI: outside [``lo``, ``hi``] loading warns
    (:class:`ScenarioWarning`), naming the key; outside [``refuse_lo``,
    ``refuse_hi``] it refuses, because the run would be meaningless (``why``).
    ``zero``: 0 is allowed as "none" (no gravity, no buoyancy)."""

    lo: float
    hi: float
    unit: str = ""
    refuse_lo: float = -math.inf
    refuse_hi: float = math.inf
    zero: bool = False
    why: str = ""

    def check(self, source: str, where: str, value) -> None:
        if not isinstance(value, (int, float)) or isinstance(value, bool) or (self.zero and value == 0):
            return
        unit = f" {self.unit}" if self.unit else ""
        if not self.refuse_lo <= value <= self.refuse_hi:
            edge = f"at least {self.refuse_lo:g}" if value < self.refuse_lo else f"at most {self.refuse_hi:g}"
            raise ScenarioError(f"{source}: {where}: must be {edge}{unit} ({self.why}), got {value!r}")
        if not self.lo <= value <= self.hi:
            warnings.warn(
                f"{source}: {where}: {value:g}{unit} is outside its physical range {self.lo:g} to {self.hi:g}{unit}",
                ScenarioWarning,
                stacklevel=2,
            )
