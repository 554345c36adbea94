"""Key-by-key reading of YAML files with errors that name the file, the key and the form.

Shared by every YAML the stack reads (system descriptions, trajectories), so that a malformed
file always fails the same way.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml


def read_yaml(path: Path, error: type[ValueError], what: str) -> Any:
    """The parsed contents of a YAML file; ``error`` naming the file (the ``what``: "system
    file", ...) when it cannot be read or is not YAML."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML ({exc})") from None


class KeyReader:
    """Reads values out of a parsed YAML file; every error names the file, the key path and
    the expected form, as an instance of the error type the caller chose."""

    def __init__(self, source: str, error: type[ValueError] = ValueError) -> None:
        self.source = source
        self.error = error

    def fail(self, key: str, expected: str, got: Any = None) -> ValueError:
        got_text = "" if got is None else f", got {got!r}"
        return self.error(f"{self.source}: key '{key}': expected {expected}{got_text}")

    def mapping(self, value: Any, key: str, allowed: set[str], required: set[str]) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, "a mapping", value)
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise self.fail(f"{key}.{unknown[0]}", f"one of {sorted(allowed)} (unknown key)")
        missing = sorted(required - set(value))
        if missing:
            raise self.fail(f"{key}.{missing[0]}", "this key (missing)")
        return value

    def number(self, value: Any, key: str, positive: bool = False, nonneg: bool = False) -> float:
        # PyYAML reads 120.0e9 (no exponent sign) as a string: accept numeric strings.
        if isinstance(value, bool):
            raise self.fail(key, "a number", value)
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise self.fail(key, "a number", value) from None
        if not np.isfinite(x):
            raise self.fail(key, "a finite number", value)
        if positive and x <= 0.0:
            raise self.fail(key, "a positive number", value)
        if nonneg and x < 0.0:
            raise self.fail(key, "a non-negative number", value)
        return x

    def vector(self, value: Any, key: str, size: int) -> np.ndarray:
        if not isinstance(value, list | tuple) or len(value) != size:
            raise self.fail(key, f"a list of {size} numbers", value)
        return np.array([self.number(v, f"{key}[{i}]") for i, v in enumerate(value)])

    def integer(self, value: Any, key: str, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(key, f"an integer >= {minimum}", value)
        return value

    def boolean(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(key, "true or false", value)
        return value
