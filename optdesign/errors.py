"""Exception hierarchy of optdesign.

Every error the package raises on purpose derives from :class:`OptdesignError`, so the
CLI can print one line and exit with status 2 instead of a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


class OptdesignError(Exception):
    """Base class of every error raised by optdesign on purpose."""


class ConfigError(OptdesignError):
    """A data file (robot, patient, study) is malformed.

    Attributes:
        path: File that was being read.
        key: Dotted key inside the file (e.g. ``rows[3].alpha``).
        expected: What the key should hold.
        found: What was found instead (its repr, or ``"missing"``).
    """

    def __init__(self, path: str | Path, key: str, expected: str, found: Any):
        self.path = str(path)
        self.key = key
        self.expected = expected
        self.found = found
        super().__init__(f"{self.path}: key '{key}': expected {expected}, found {found}")


class InputError(OptdesignError, ValueError):
    """An argument passed to a public function is invalid (shape, range, type)."""


class JointLimitError(InputError):
    """A joint value lies outside its limits.

    Attributes:
        joint: Joint index (0-based).
        value: Offending value in [rad] or [m].
        lower: Lower limit.
        upper: Upper limit.
    """

    def __init__(self, joint: int, value: float, lower: float, upper: float, what: str = "q"):
        self.joint, self.value, self.lower, self.upper = joint, value, lower, upper
        super().__init__(
            f"{what}[{joint}] = {value:.6g} is outside its limits [{lower:.6g}, {upper:.6g}]"
        )


class SolverError(OptdesignError):
    """A numerical back end (IPOPT, an IK kernel) failed; carries its status."""

    def __init__(self, solver: str, status: str, detail: str = ""):
        self.solver, self.status = solver, status
        super().__init__(f"{solver} failed: {status}" + (f" ({detail})" if detail else ""))


class OutputError(OptdesignError):
    """An output folder may not be written: not the tool's own, protected, or being written.

    Raised before anything is deleted or written (:mod:`optdesign.results_format.output`).
    """
