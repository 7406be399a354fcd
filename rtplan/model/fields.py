"""Typed access to parsed TOML, raising :class:`~rtplan.mdp.errors.ModelError` at the first fault.

Every reader of a model-file section takes a :class:`Fields` bound to the file, so that each
fault names the file, the dotted entry and what is wrong, in one line.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from ..mdp.errors import ModelError

ROW_SUM_TOLERANCE = 1e-9   # how far a probability row may sum from 1 (nothing is renormalised)


def kind(value: Any) -> str:
    """What a TOML value is, in words ("an integer", "a table", ...)."""
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


class Fields:
    """Typed look-ups in the parsed TOML of the model file ``path``."""

    def __init__(self, path: Path | str):
        self.path = path

    def fail(self, entry: str, fault: str) -> NoReturn:
        """Raise the ModelError of ``entry``."""
        raise ModelError(self.path, entry, fault)

    def table(self, parent: dict, key: str, entry: str, required: bool = True) -> dict:
        """The table ``parent[key]``; not a table is a fault, and so is missing when
        ``required`` (otherwise missing is the empty table)."""
        if key not in parent:
            if not required:
                return {}
            self.fail(entry, "missing section" if "." not in entry else "missing table")
        value = parent[key]
        if not isinstance(value, dict):
            self.fail(entry, f"must be a table, not {kind(value)}")
        return value

    def only(self, table: dict, allowed: set[str], entry: str) -> None:
        """Fault on the first key of ``table`` that is not ``allowed``."""
        unknown = sorted(set(table) - allowed)
        if unknown:
            self.fail(f"{entry}.{unknown[0]}" if entry else unknown[0],
                      f"unknown key (expected one of: {', '.join(sorted(allowed))})")

    def string(self, table: dict, key: str, entry: str, default: str | None = None) -> str:
        """The string ``table[key]`` (``default`` when absent, if given)."""
        if key not in table:
            if default is not None:
                return default
            self.fail(entry, "missing key")
        value = table[key]
        if not isinstance(value, str):
            self.fail(entry, f"must be a string, not {kind(value)}")
        return value

    def number(self, value: Any, entry: str) -> float:
        """A finite number (integer or float, not a boolean)."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(entry, f"must be a number, not {kind(value)}")
        if not math.isfinite(value):
            self.fail(entry, f"must be finite, not {value}")
        return float(value) + 0.0       # -0.0 is 0: the same number, without the sign

    def required_number(self, table: dict, key: str, entry: str) -> float:
        """:meth:`number` of ``table[key]``, which must be present."""
        if key not in table:
            self.fail(entry, "missing key")
        return self.number(table[key], entry)

    def integer(self, table: dict, key: str, entry: str, minimum: int,
                maximum: int | None = None) -> int:
        """The integer ``table[key]``, at least ``minimum`` (and at most ``maximum``, if given)."""
        if key not in table:
            self.fail(entry, "missing key")
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(entry, f"must be an integer, not {kind(value)}")
        if maximum is not None and not minimum <= value <= maximum:
            self.fail(entry, f"must be from {minimum} to {maximum}, not {value}")
        if value < minimum:
            self.fail(entry, f"must be at least {minimum}, not {value}")
        return value

    def optional_integer(self, table: dict, key: str, entry: str, minimum: int,
                         maximum: int | None = None) -> int | None:
        """:meth:`integer`, or None when ``key`` is absent."""
        return self.integer(table, key, entry, minimum, maximum) if key in table else None

    def labelled(self, table: dict, labels: tuple[str, ...], entry: str) -> np.ndarray:
        """The numbers of the inline table ``{label = number, ...}`` with exactly ``labels``,
        in that order."""
        self.only(table, set(labels), entry)
        return np.array([self.required_number(table, label, f"{entry}.{label}")
                         for label in labels])

    def csv_lines(self, relative: str, entry: str) -> tuple[Path, list[list[str]]]:
        """The path of the CSV file ``relative`` to the model file, and its rows."""
        import csv  # here: most model files have no CSV, and start-up counts
        path = Path(self.path).parent / relative
        try:
            if not path.is_file():
                self.fail(entry, f"{str(path)!r} is not a file")
            with path.open(newline="", encoding="utf-8-sig") as handle:  # spreadsheets add a BOM
                return path, list(csv.reader(handle))
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            self.fail(entry, f"cannot read {str(path)!r} "
                      f"({getattr(exc, 'strerror', None) or exc})")

    def probability_row(self, values: Any, width: int, entry: str) -> np.ndarray:
        """An array of ``width`` probabilities that sums to 1."""
        if not isinstance(values, list):
            self.fail(entry, f"must be an array of {width} probabilities, not {kind(values)}")
        if len(values) != width:
            self.fail(entry, f"has {len(values)} entries, expected {width}")
        row = np.array([self.number(v, f"{entry}[{i}]") for i, v in enumerate(values)])
        self.check_distribution(row, entry)
        return row

    def check_distribution(self, row: np.ndarray, entry: str) -> None:
        """Fault unless ``row`` is non-negative and sums to 1 within ROW_SUM_TOLERANCE."""
        negative = np.flatnonzero(row < 0)
        if negative.size:
            self.fail(entry, f"probability {float(row[negative[0]])!r} is negative")
        total = float(row.sum())
        if abs(total - 1.0) > ROW_SUM_TOLERANCE:
            self.fail(entry, f"probabilities sum to {total!r}, not 1 (tolerance "
                      f"{ROW_SUM_TOLERANCE:g}; rtplan does not renormalise)")
